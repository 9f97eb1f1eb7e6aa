"""Drawing the virtual object on the frame: a small CPU rasterizer with a z-buffer and lighting.

The paper registers its virtual objects with OpenGL (§3, Fig. 1); for video output we rasterize
on the CPU (Numba): perspective projection with the tracked pose, per-pixel depth test (hidden
surfaces removed), Lambert + ambient shading with a head light, perspective-correct depth.
Objects: a cube, coordinate axes, or any OBJ / glTF (.glb) / PLY mesh, placed on the plane.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from cgvr.ar.pose import Intrinsics, Pose, project
from cgvr.core.errors import InputError
from cgvr.core.mesh import Mesh
from cgvr.core.raster import rasterize


@dataclass
class ArObject:
    """A triangle mesh in plane units (Z out of the plane), with per-vertex colours in [0, 1]."""

    name: str
    positions: np.ndarray  # (V, 3)
    triangles: np.ndarray  # (T, 3) int
    colors: np.ndarray  # (V, 3)
    kind: str = "mesh"  # "mesh" or "axes"


def cube(size: float = 0.5) -> ArObject:
    """A cube of side ``size`` standing on the plane's centre, each face its own colour."""
    s = size / 2.0
    faces = [  # (normal axis, sign, colour)
        ((0, 0, 1), (0.95, 0.75, 0.2)),
        ((0, 0, -1), (0.4, 0.4, 0.4)),
        ((1, 0, 0), (0.85, 0.25, 0.25)),
        ((-1, 0, 0), (0.25, 0.6, 0.9)),
        ((0, 1, 0), (0.3, 0.8, 0.35)),
        ((0, -1, 0), (0.75, 0.4, 0.85)),
    ]
    pos, tris, cols = [], [], []
    for n, c in faces:
        n = np.array(n, float)
        a = np.array([n[1], n[2], n[0]]) if n[0] == 0 else np.array([0.0, 1.0, 0.0])
        b = np.cross(n, a)
        a = np.cross(b, n)
        base = len(pos)
        for u, v in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            pos.append(n * s + a * s * u + b * s * v)
            cols.append(c)
        tris += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    p = np.array(pos)
    p[:, 2] += s  # rest on the plane
    return ArObject("cube", p, np.array(tris, np.int64), np.array(cols, float))


def axes(length: float = 0.5) -> ArObject:
    """X (red), Y (green), Z (blue, out of the plane) from the plane's centre."""
    p = np.array([[0, 0, 0], [length, 0, 0], [0, length, 0], [0, 0, length]], float)
    return ArObject("axes", p, np.zeros((0, 3), np.int64), np.eye(4)[:, :3], kind="axes")


def object_from_mesh(
    meshes: list[Mesh], *, size: float = 0.6, up: str = "y", name: str = "mesh"
) -> ArObject:
    """Fit meshes on the plane: footprint ``size`` wide, base at Z = 0, centred; ``up`` = the
    model's up axis (glTF/OBJ are usually Y-up; ``z`` keeps the model's axes).
    """
    pos, tris, cols = [], [], []
    base = 0
    for m in meshes:
        if len(m.triangles) == 0:
            continue
        p = np.asarray(m.positions, float)
        if m.colors is not None:
            c = np.asarray(m.colors, float)[:, :3]
        elif m.material is not None:
            c = np.tile(np.asarray(m.material.base_color[:3], float), (len(p), 1))
        else:
            c = np.tile([0.8, 0.8, 0.85], (len(p), 1))
        pos.append(p)
        cols.append(c)
        tris.append(np.asarray(m.triangles, np.int64) + base)
        base += len(p)
    if not pos:
        raise InputError(f"{name} has no triangles to draw; give a mesh with faces")
    P = np.vstack(pos)
    if up == "y":
        P = P @ np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # (x, y, z) → (x, -z, y)
    elif up != "z":
        raise InputError("up must be 'y' or 'z'")
    lo, hi = P.min(axis=0), P.max(axis=0)
    extent = max(hi[0] - lo[0], hi[1] - lo[1], 1e-9)
    if not np.all(np.isfinite(P)) or extent <= 1e-9:
        raise InputError(f"{name} is degenerate (no extent); give another mesh")
    s = size / extent
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return ArObject(name, (P - centre) * s, np.vstack(tris), np.vstack(cols))


def load_object(path: str | Path, *, size: float = 0.6, up: str = "y") -> ArObject:
    """An OBJ, glTF binary (.glb) or PLY file as an :class:`ArObject`."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext == ".obj":
        from cgvr.core.exchange.obj import read_obj

        meshes = [read_obj(p).mesh]
    elif ext == ".glb":
        from cgvr.core.exchange.gltf import read_glb

        doc = read_glb(p)
        meshes = _glb_world_meshes(doc)
    elif ext == ".ply":
        from cgvr.core.exchange.ply import read_ply

        meshes = [read_ply(p)]
    else:
        raise InputError(f"{p}: objects are .obj, .glb or .ply files (or 'cube' / 'axes')")
    return object_from_mesh(meshes, size=size, up=up, name=p.name)


def _glb_world_meshes(doc: object) -> list[Mesh]:
    """The document's meshes placed by their nodes' rest transforms."""
    meshes: list[Mesh] = list(doc.meshes)  # type: ignore[attr-defined]
    try:
        world = doc.node_world_matrices()  # type: ignore[attr-defined]
    except Exception:
        return meshes
    placed: list[Mesh] = []
    used = set()
    for ni, node in enumerate(doc.nodes):  # type: ignore[attr-defined]
        if node.mesh is None or node.mesh >= len(doc.mesh_primitives):  # type: ignore[attr-defined]
            continue
        for k in doc.mesh_primitives[node.mesh]:  # type: ignore[attr-defined]
            m = meshes[k]
            M = world[ni]
            p = np.asarray(m.positions, float) @ M[:3, :3].T + M[:3, 3]
            placed.append(Mesh(m.name, p, m.triangles, colors=m.colors, material=m.material))
            used.add(k)
    placed += [m for k, m in enumerate(meshes) if k not in used]
    return placed


def render_object(
    frame: np.ndarray,
    obj: ArObject,
    pose: Pose,
    intrinsics: Intrinsics,
    *,
    ambient: float = 0.35,
) -> np.ndarray:
    """Draw ``obj`` on a copy of the BGR ``frame`` with the plane's ``pose``."""
    out = frame.copy()
    if obj.kind == "axes":
        pts = project(obj.positions, pose, intrinsics)
        if not np.all(np.isfinite(pts)):
            return out
        o = tuple(round(float(v)) for v in pts[0])
        for i, col in ((1, (0, 0, 255)), (2, (0, 200, 0)), (3, (255, 80, 0))):
            cv2.arrowedLine(
                out, o, tuple(round(float(v)) for v in pts[i]), col, 3, cv2.LINE_AA, tipLength=0.12
            )
        return out
    R, t = pose.R, pose.tvec
    cam = obj.positions @ R.T + t
    # distortion-aware projection of the vertices; depth from the camera frame
    pix = project(obj.positions, pose, intrinsics)
    tri = obj.triangles
    # face normals in camera space → flat Lambert shading from a head light, both sides lit
    e1 = cam[tri[:, 1]] - cam[tri[:, 0]]
    e2 = cam[tri[:, 2]] - cam[tri[:, 0]]
    n = np.cross(e1, e2)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    centre = cam[tri].mean(axis=1)
    view = -centre / np.maximum(np.linalg.norm(centre, axis=1, keepdims=True), 1e-12)
    lam = np.abs(np.einsum("ij,ij->i", n, view))
    k = ambient + (1 - ambient) * lam
    # flat shading: unshare vertices so each triangle carries its own light
    flat_idx = tri.reshape(-1)
    shade = (obj.colors[flat_idx] * np.repeat(k, 3)[:, None])[:, ::-1].copy()  # RGB → BGR
    xy = pix[flat_idx].astype(np.float64)
    z = cam[flat_idx, 2]
    tris = np.arange(len(flat_idx), dtype=np.int64).reshape(-1, 3)
    tris = tris[(z[tris] > 0).all(axis=1)]  # behind the camera: skipped
    # 1/z is linear in screen space, so -1/z is an exact depth for the z-buffer
    depth = -1.0 / np.where(z > 0, z, 1.0)
    return rasterize(xy, depth, np.clip(shade, 0.0, 1.0), tris, out / 255.0, supersample=1)


def draw_outline(
    frame: np.ndarray, outline: np.ndarray, color: tuple[int, int, int] = (0, 255, 0)
) -> np.ndarray:
    """The tracked plane's outline on the frame (in place; returned for chaining)."""
    cv2.polylines(frame, [np.round(outline).astype(np.int32)], True, color, 2, cv2.LINE_AA)
    return frame


def make_object(spec: str, *, size: float = 0.5, up: str = "y") -> ArObject:
    """``cube``, ``axes`` or a mesh file path."""
    if spec == "cube":
        return cube(size)
    if spec == "axes":
        return axes(size)
    return load_object(spec, size=size, up=up)


__all__ = [
    "ArObject",
    "axes",
    "cube",
    "draw_outline",
    "load_object",
    "make_object",
    "object_from_mesh",
    "render_object",
]
