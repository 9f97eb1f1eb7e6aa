"""COLLADA → meta-files, with diffs against a base model (paper 02 §2, "Meta-file Data Sample").

A meta-file is the paper's compact text form of a model, ready for element-based drawing: per
object the vertex coordinates, their normals, the triangle indices grouped by material, and a
materials table (faces using it, RGBA normalized to [0, 1]) so a renderer draws each material's
faces with one call, advancing an offset into the index buffer (the paper's ``draw()``)::

    #upper_head.dae
    object:base_039-mesh
    {
      vertices:2517
      {
        0 2.8f,1.38f,-0.66f,
        ...
      }
      normals:2517
      { ... }
      indices:4311
      {
        0 0,1,2,
        ...
      }
      materials:6
      {
        0 3509,0.51f,0.37f,0.31f,1.0f,
        ...
      }
    }

Polygons are triangulated by :mod:`cgvr.collada`; normals are recomputed per triangle by the
cross product of two edges (the vertices are unshared so each carries its triangle's normal), or
— ``smooth=True`` — as area-weighted vertex normals over shared vertices.

A **diff** (the paper's variation of a base model) starts with ``#name`` then
``base:<file> <fingerprint>`` and lists, per object, only the vertices and normals that differ
(``vertices:<count> changed:<k>``, each row ``index x,y,z``); an object whose topology differs
is written in full; an object not listed equals the base's. :func:`apply_diff` duplicates the
base and applies the changes; a diff against another base is refused by its fingerprint.
Numbers are written as the shortest decimal that reads back to the same float32, so
dae → meta → mesh is exact.
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from cgvr.core.errors import FileFormatError, InputError
from cgvr.core.io import read_text_limited, version_problem, write_text_atomic, writer_tag
from cgvr.core.mesh import Material, Mesh, compute_vertex_normals

#: Largest meta-file read (bytes).
MAX_META_BYTES = 256 * 1024 * 1024
#: The meta-file/diff format version this cgvr writes (``version:1 cgvr X`` after the
#: ``#name`` line) and the newest it reads; a file without the line is version 1.
META_VERSION = 1


def _version_line() -> str:
    return f"version:{META_VERSION} {writer_tag()}"


@dataclass
class MetaMaterial:
    """One row of the materials block: the faces it colours, RGBA in [0, 1], and its name."""

    faces: int
    rgba: tuple[float, float, float, float]
    name: str = ""


@dataclass
class MetaObject:
    """One ``object:`` block: float32 vertices/normals (V, 3), triangles (T, 3) grouped by
    material (the first ``materials[0].faces`` triangles are material 0, and so on)."""

    name: str
    vertices: np.ndarray
    normals: np.ndarray
    indices: np.ndarray
    materials: list[MetaMaterial]

    def check(self, where: str = "") -> None:
        """Refuse inconsistent counts (the ways a meta-file can be broken)."""
        w = f"{where}object {self.name!r}"
        v = len(self.vertices)
        if self.normals.shape != self.vertices.shape:
            raise FileFormatError(
                f"{w}: {len(self.normals)} normals for {v} vertices; they must match"
            )
        if self.indices.size and (self.indices.min() < 0 or self.indices.max() >= v):
            raise FileFormatError(
                f"{w}: a triangle indexes vertex {int(self.indices.max())}, but there are only "
                f"{v} vertices"
            )
        faces = sum(m.faces for m in self.materials)
        if faces != len(self.indices):
            raise FileFormatError(
                f"{w}: the materials colour {faces} faces but there are {len(self.indices)} "
                "triangles; the face counts must add up to the indices count"
            )

    def to_mesh(self) -> Mesh:
        """A :class:`cgvr.core.mesh.Mesh` with per-vertex colours from the materials."""
        colors = np.ones((len(self.vertices), 4))
        start = 0
        for m in self.materials:
            tri = self.indices[start : start + m.faces]
            colors[tri.ravel()] = m.rgba
            start += m.faces
        return Mesh(
            self.name,
            self.vertices.astype(np.float64),
            self.indices.astype(np.int64),
            normals=self.normals.astype(np.float64),
            colors=np.clip(colors, 0, 1),
            material=Material(name=self.name, roughness=0.6),
        )


@dataclass
class MetaModel:
    """A whole meta-file: its source name and objects; ``base`` / ``fingerprint`` set on
    diffs (which base they were made against)."""

    source: str
    objects: list[MetaObject] = field(default_factory=list)
    base: str | None = None
    base_fingerprint: str | None = None

    def object(self, name: str) -> MetaObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(name)

    def fingerprint(self) -> str:
        """A hash of the geometry (float32 bytes, indices, materials): what a diff names."""
        h = hashlib.sha256()
        for o in self.objects:
            h.update(o.name.encode())
            h.update(np.ascontiguousarray(o.vertices, np.float32).tobytes())
            h.update(np.ascontiguousarray(o.indices, np.int64).tobytes())
            for m in o.materials:
                h.update(f"{m.faces},{m.rgba}".encode())
        return h.hexdigest()[:16]

    def meshes(self) -> list[Mesh]:
        return [o.to_mesh() for o in self.objects]

    @property
    def vertex_count(self) -> int:
        return sum(len(o.vertices) for o in self.objects)

    @property
    def triangle_count(self) -> int:
        return sum(len(o.indices) for o in self.objects)


# ---------------------------------------------------------------------- building


def flat_object(
    name: str,
    positions: np.ndarray,
    groups: list[tuple[np.ndarray, tuple[float, float, float, float], str]],
    *,
    smooth: bool = False,
) -> MetaObject:
    """An object from vertex positions and per-material triangle groups.

    Flat (default): every triangle gets its own three vertices and the normal of its plane,
    ``normalize((b - a) × (c - a))`` (§2: "recalculate the normal vector for every triangle by
    performing a cross product"). ``smooth``: vertices stay shared and get area-weighted
    normals (:func:`cgvr.core.mesh.compute_vertex_normals`).
    """
    # normals from the coordinates as stored (float32), so a reader recomputing them agrees
    pos = np.asarray(positions, dtype=np.float32).astype(np.float64)
    tris = [np.asarray(t, dtype=np.int64).reshape(-1, 3) for t, _, _ in groups]
    mats = [MetaMaterial(len(t), _rgba(c), n) for t, (_, c, n) in zip(tris, groups, strict=True)]
    allt = np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)
    if smooth:
        normals = compute_vertex_normals(pos, allt) if len(allt) else np.zeros_like(pos)
        return MetaObject(name, pos.astype(np.float32), normals.astype(np.float32), allt, mats)
    corners = pos[allt]  # (T, 3, 3)
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0, n / np.maximum(length, 1e-300), 0.0)
    verts = corners.reshape(-1, 3)
    normals = np.repeat(n, 3, axis=0)
    idx = np.arange(len(verts), dtype=np.int64).reshape(-1, 3)
    return MetaObject(name, verts.astype(np.float32), normals.astype(np.float32), idx, mats)


def _rgba(c: tuple[float, ...] | np.ndarray) -> tuple[float, float, float, float]:
    """RGBA in [0, 1]: 8-bit colours (any component above 1) are divided by 255 (§2)."""
    a = np.asarray(c, dtype=np.float64).ravel()
    if a.size == 3:
        a = np.append(a, 1.0 if a.max() <= 1 else 255.0)
    if a.max() > 1.0:
        a = a / 255.0
    a = np.clip(a, 0.0, 1.0).astype(np.float32)
    return tuple(float(x) for x in a)  # type: ignore[return-value]


def model_to_meta(
    model: object,
    *,
    smooth: bool = False,
    morph_weights: dict[str, float] | None = None,
) -> MetaModel:
    """A :class:`cgvr.collada.Model` as a meta-file: one object per COLLADA geometry, its
    primitive groups as materials; positions in the scene's rest pose (metres, Y up) with the
    file's morph targets at ``morph_weights`` (name → weight; unnamed targets at the file's
    default weights)."""
    from cgvr.collada import skin

    objects: dict[str, tuple[list[np.ndarray], list]] = {}
    order: list[str] = []
    wanted = dict(morph_weights or {})
    used: set[str] = set()
    for i, mesh in enumerate(model.meshes):  # type: ignore[attr-defined]
        weights = None
        if mesh.morph_names:
            weights = np.array(mesh.morph_weights, dtype=np.float64, copy=True)
            if weights.shape != (len(mesh.morph_names),):
                weights = np.zeros(len(mesh.morph_names))
            for k, n in enumerate(mesh.morph_names):
                if n in wanted:
                    weights[k] = wanted[n]
                    used.add(n)
        pos = skin(model, None, i, morph_weights=weights)  # type: ignore[arg-type]
        key = mesh.geometry or mesh.name
        if key not in objects:
            objects[key] = ([], [])
            order.append(key)
        objects[key][0].append(pos)
        objects[key][1].append((mesh.indices, mesh.material.diffuse, mesh.material.name))
    unknown = set(wanted) - used
    if unknown:
        names = sorted({n for m in model.meshes for n in m.morph_names})  # type: ignore[attr-defined]
        raise InputError(
            f"no morph target named {', '.join(sorted(unknown))} in the file; its targets are "
            f"{', '.join(names) if names else '(none)'}"
        )
    out = MetaModel(Path(getattr(model, "source", "") or getattr(model, "name", "model")).name)
    for key in order:
        parts, groups = objects[key]
        offsets = np.cumsum([0] + [len(p) for p in parts])
        pos = np.concatenate(parts)
        gs = [(g[0] + offsets[k], g[1], g[2]) for k, g in enumerate(groups)]
        out.objects.append(flat_object(key, pos, gs, smooth=smooth))
    return out


def mesh_to_meta(mesh: Mesh, source: str = "", *, smooth: bool = False) -> MetaModel:
    """A :class:`cgvr.core.mesh.Mesh` as a meta-file: triangles grouped by the colour of their
    first vertex (one material per distinct colour)."""
    if mesh.colors is not None:
        col = np.round(mesh.colors[mesh.triangles[:, 0], :3], 4)
        uniq, inv = np.unique(col, axis=0, return_inverse=True)
    else:
        uniq, inv = np.array([[0.8, 0.8, 0.8]]), np.zeros(len(mesh.triangles), np.int64)
    groups = [
        (mesh.triangles[inv.ravel() == k], (*uniq[k], 1.0), f"material_{k}")
        for k in range(len(uniq))
    ]
    obj = flat_object(mesh.name, mesh.positions, groups, smooth=smooth)
    return MetaModel(source or mesh.name, [obj])


# ---------------------------------------------------------------------- text format


def _floats(a: np.ndarray, precision: int | None) -> list[str]:
    """Each float32 row as ``x,y,z`` with an ``f`` suffix (Java float literals, as the paper)."""
    a = np.asarray(a, dtype=np.float32)
    if precision is not None:
        cells = [f"{float(x):.{precision}f}".rstrip("0").rstrip(".") or "0" for x in a.ravel()]
        cells = [c if c not in ("-0", "") else "0" for c in cells]
    else:
        cells = _shortest32(a.ravel())
    w = a.shape[1]
    return [",".join(c + "f" for c in cells[k * w : (k + 1) * w]) + "," for k in range(len(a))]


def _shortest32(v: np.ndarray) -> list[str]:
    """The shortest ``%g`` text of each float32 that reads back to the same float32 (6 to 9
    significant digits; 9 always round-trips)."""
    vals = v.astype(np.float64).tolist()
    out = [f"{x:.6g}" for x in vals]
    for p in (7, 8, 9):
        back = np.array(out, dtype=np.float64).astype(np.float32)
        bad = np.flatnonzero(back != v)
        if not len(bad):
            break
        for k in bad.tolist():
            out[k] = f"{vals[k]:.{p}g}"
    return out


def _block(
    lines: list[str],
    label: str,
    rows: list[str],
    ids: np.ndarray | None = None,
    changed: int | None = None,
    count: int | None = None,
) -> None:
    head = f"  {label}:{count if count is not None else len(rows)}"
    if changed is not None:
        head += f" changed:{changed}"
    lines.append(head)
    lines.append("  {")
    keys = range(len(rows)) if ids is None else ids
    lines.extend(f"    {int(k)} {r}" for k, r in zip(keys, rows, strict=True))
    lines.append("  }")


def _object_lines(o: MetaObject, precision: int | None) -> list[str]:
    lines = [f"object:{o.name}", "{"]
    _block(lines, "vertices", _floats(o.vertices, precision))
    _block(lines, "normals", _floats(o.normals, precision))
    _block(lines, "indices", [",".join(str(int(v)) for v in t) + "," for t in o.indices])
    mats = [f"{m.faces}," + _floats(np.array([m.rgba]), precision)[0] for m in o.materials]
    _block(lines, "materials", mats)
    lines.append("}")
    return lines


def format_meta(meta: MetaModel, precision: int | None = None) -> str:
    """The paper's text form. ``precision`` = decimals (lossy, like the paper's sample);
    None (default) = exact float32."""
    lines = [f"#{meta.source}", _version_line()]
    for o in meta.objects:
        lines += _object_lines(o, precision)
    return "\n".join(lines) + "\n"


def write_meta(path: str | os.PathLike[str], meta: MetaModel, precision: int | None = None) -> Path:
    """Write atomically (no partial file on failure)."""
    write_text_atomic(path, format_meta(meta, precision))
    return Path(path)


def diff_meta(
    base: MetaModel, variant: MetaModel, base_name: str = "base.meta", tol: float = 0.0
) -> str:
    """The variant as a diff against ``base``: only what differs (§2). Vertices/normals that
    moved by more than ``tol`` are listed; objects with other topology are written whole."""
    lines = [f"#{variant.source}", _version_line(), f"base:{base_name} {base.fingerprint()}"]
    names = {o.name for o in base.objects}
    for o in variant.objects:
        if o.name not in names:
            lines += _object_lines(o, None)
            continue
        b = base.object(o.name)
        same_topology = (
            o.vertices.shape == b.vertices.shape
            and np.array_equal(o.indices, b.indices)
            and [(m.faces, m.rgba) for m in o.materials] == [(m.faces, m.rgba) for m in b.materials]
        )
        if not same_topology:
            lines += _object_lines(o, None)
            continue
        dv = np.flatnonzero(np.abs(o.vertices - b.vertices).max(axis=1) > tol)
        dn = np.flatnonzero(np.abs(o.normals - b.normals).max(axis=1) > tol)
        if not len(dv) and not len(dn):
            continue
        lines += [f"object:{o.name}", "{"]
        _block(lines, "vertices", _floats(o.vertices[dv], None), dv, len(dv), len(o.vertices))
        _block(lines, "normals", _floats(o.normals[dn], None), dn, len(dn), len(o.normals))
        lines.append("}")
    return "\n".join(lines) + "\n"


_HEAD = re.compile(r"^(vertices|normals|indices|materials):(\d+)(?: changed:(\d+))?$")


class _Reader:
    def __init__(self, text: str, where: str) -> None:
        self.lines = text.splitlines()
        self.i = 0
        self.where = where

    def err(self, msg: str) -> FileFormatError:
        return FileFormatError(f"{self.where}: line {self.i + 1}: {msg}")

    def next(self) -> str | None:
        while self.i < len(self.lines):
            s = self.lines[self.i].strip()
            if s:
                return s
            self.i += 1
        return None

    def take(self) -> str:
        s = self.next()
        if s is None:
            raise FileFormatError(f"{self.where}: the file ends inside a block")
        self.i += 1
        return s

    def expect(self, tok: str) -> None:
        s = self.take()
        if s != tok:
            self.i -= 1
            raise self.err(f"expected {tok!r}, found {s[:40]!r}")


def _parse_rows(
    rows: list[str], width: int, r: _Reader, label: str, first: int, integer: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``k a,b,c,`` → (ids, values) vectorized; a malformed row is named by its line."""
    if not rows:
        return np.zeros(0, np.int64), np.zeros((0, width))
    joined = " ".join(rows).replace("f", "").replace(",", " ")
    try:
        vals = np.array(joined.split(), dtype=np.float64)
    except ValueError:
        for k, row in enumerate(rows):
            try:
                np.array(row.replace("f", "").replace(",", " ").split(), dtype=np.float64)
            except ValueError:
                r.i = first + k
                raise r.err(f"{label}: {row[:60]!r} is not numbers") from None
        raise r.err(f"{label}: not numbers") from None
    if vals.size != len(rows) * (width + 1):
        for k, row in enumerate(rows):
            n = len(row.replace("f", "").replace(",", " ").split())
            if n != width + 1:
                r.i = first + k
                raise r.err(
                    f"{label}: a row needs an index and {width} numbers, this one has {n - 1}"
                )
    vals = vals.reshape(len(rows), width + 1)
    if not np.all(np.isfinite(vals)):
        raise r.err(f"{label}: a value is not finite")
    ids = vals[:, 0]
    if np.any(ids != np.round(ids)) or (integer and np.any(vals[:, 1:] != np.round(vals[:, 1:]))):
        raise r.err(f"{label}: indices must be whole numbers")
    return ids.astype(np.int64), vals[:, 1:]


def _read_block(r: _Reader) -> tuple[str, int, int | None, np.ndarray, np.ndarray]:
    line = r.take()
    m = _HEAD.match(line)
    if not m:
        r.i -= 1
        raise r.err(f"expected vertices:/normals:/indices:/materials: N, found {line[:40]!r}")
    label, count, changed = m.group(1), int(m.group(2)), m.group(3)
    r.expect("{")
    first = r.i
    rows: list[str] = []
    while True:
        s = r.take()
        if s == "}":
            break
        rows.append(s)
    width = {"vertices": 3, "normals": 3, "indices": 3, "materials": 5}[label]
    ids, vals = _parse_rows(rows, width, r, label, first, label == "indices")
    expect_rows = int(changed) if changed is not None else count
    if len(rows) != expect_rows:
        r.i = first - 2
        raise r.err(
            f"{label}:{count}{' changed:' + changed if changed else ''} announces "
            f"{expect_rows} rows but the block has {len(rows)}"
        )
    if changed is None and not np.array_equal(ids, np.arange(count)):
        raise r.err(f"{label}: rows must be numbered 0..{count - 1} in order")
    if changed is not None and len(ids) and (ids.min() < 0 or ids.max() >= count):
        raise r.err(f"{label}: a changed row's index is outside 0..{count - 1}")
    return label, count, (int(changed) if changed is not None else None), ids, vals


def _check_version(line: str, r: _Reader) -> int:
    """``version:N [writer]``: N up to :data:`META_VERSION` reads; a newer one is refused
    naming what wrote it (there is no older version: files without the line are version 1)."""
    head, _, writer = line[8:].strip().partition(" ")
    if not head.isdigit() or len(head) > 9:
        raise r.err(f"'version:' needs a whole number, found {head[:40]!r}")
    version = int(head)
    problem = version_problem(version, current=META_VERSION, what="meta-file", written_by=writer)
    if problem:
        raise r.err(problem)
    return version


def parse_meta(text: str, where: str = "<meta>") -> MetaModel:
    """Parse a meta-file or a diff; every defect is a :class:`FileFormatError` with its line."""
    r = _Reader(text, where)
    first = r.next()
    if first is None or not first.startswith("#"):
        raise r.err("a meta-file starts with '#<source name>'")
    meta = MetaModel(first[1:].strip())
    r.i += 1
    s = r.next()
    if s is not None and s.startswith("version:"):
        _check_version(s, r)
        r.i += 1
        s = r.next()
    if s is not None and s.startswith("base:"):
        parts = s[5:].split()
        if len(parts) != 2:
            raise r.err("a diff names its base as 'base:<file> <fingerprint>'")
        meta.base, meta.base_fingerprint = parts
        r.i += 1
    while (s := r.next()) is not None:
        if not s.startswith("object:"):
            raise r.err(f"expected 'object:<name>', found {s[:40]!r}")
        name = s[7:].strip()
        r.i += 1
        r.expect("{")
        blocks: dict[str, tuple[int, int | None, np.ndarray, np.ndarray]] = {}
        while r.next() != "}":
            label, count, changed, ids, vals = _read_block(r)
            if label in blocks:
                raise r.err(f"object {name!r} has two {label} blocks")
            blocks[label] = (count, changed, ids, vals)
        r.i += 1
        obj = _object_from_blocks(name, blocks, meta.base is not None, r)
        meta.objects.append(obj)
    if not meta.objects and meta.base is None:
        raise FileFormatError(f"{where}: no object in the file")
    return meta


def _object_from_blocks(name: str, blocks: dict, is_diff: bool, r: _Reader) -> MetaObject:
    partial = any(b[1] is not None for b in blocks.values())
    if partial:
        if not is_diff:
            raise r.err(f"object {name!r} lists changed rows but the file names no base")
        if "indices" in blocks or "materials" in blocks:
            raise r.err(f"object {name!r}: a partial object carries only vertices and normals")
        obj = MetaObject(
            name,
            np.zeros((0, 3), np.float32),
            np.zeros((0, 3), np.float32),
            np.zeros((0, 3), np.int64),
            [],
        )
        obj._changes = blocks  # type: ignore[attr-defined]
        return obj
    missing = [k for k in ("vertices", "normals", "indices", "materials") if k not in blocks]
    if missing:
        raise r.err(f"object {name!r} lacks its {', '.join(missing)} block(s)")
    mats = [
        MetaMaterial(round(v[0]), _rgba(v[1:]), f"material_{k}")
        for k, v in enumerate(blocks["materials"][3])
    ]
    obj = MetaObject(
        name,
        blocks["vertices"][3].astype(np.float32),
        blocks["normals"][3].astype(np.float32),
        blocks["indices"][3].astype(np.int64).reshape(-1, 3),
        mats,
    )
    obj.check(f"line {r.i}: ")
    return obj


def read_meta(path: str | os.PathLike[str]) -> MetaModel:
    """Read a meta-file (or a diff, which still needs :func:`apply_diff`)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such meta-file")
    text = read_text_limited(p, MAX_META_BYTES, what="meta-file")
    return parse_meta(text, str(p))


def apply_diff(base: MetaModel, diff: MetaModel) -> MetaModel:
    """Rebuild the full variant: duplicate the base and apply the diff's changes (§2)."""
    if diff.base is None:
        return diff
    fp = base.fingerprint()
    if diff.base_fingerprint != fp:
        raise FileFormatError(
            f"this diff was made against {diff.base} (fingerprint {diff.base_fingerprint}), "
            f"not this base (fingerprint {fp}); load it with the base it was written against"
        )
    objects = []
    listed = {o.name: o for o in diff.objects}
    names = {o.name for o in base.objects}
    for b in base.objects:
        d = listed.get(b.name)
        if d is None:
            objects.append(b)
            continue
        changes = getattr(d, "_changes", None)
        if changes is None:
            objects.append(d)
            continue
        v, n = b.vertices.copy(), b.normals.copy()
        for label, arr in (("vertices", v), ("normals", n)):
            if label in changes:
                count, _, ids, vals = changes[label]
                if count != len(arr):
                    raise FileFormatError(
                        f"the diff's object {b.name!r} has {count} {label}, the base {len(arr)}"
                    )
                arr[ids] = vals.astype(np.float32)
        objects.append(replace(b, vertices=v, normals=n))
    for d in diff.objects:
        if d.name not in names:
            if getattr(d, "_changes", None) is not None:
                raise FileFormatError(f"the diff changes object {d.name!r}, which the base lacks")
            objects.append(d)
    return MetaModel(diff.source, objects)


def load_meta(path: str | os.PathLike[str], base: MetaModel | None = None) -> MetaModel:
    """Read a meta-file; a diff is rebuilt on ``base`` (required for diffs)."""
    meta = read_meta(path)
    if meta.base is not None:
        if base is None:
            raise InputError(f"{path} is a diff against {meta.base}; give its base model too")
        return apply_diff(base, meta)
    return meta


def meshes_equal(a: MetaModel, b: MetaModel) -> bool:
    """Same objects, float32 geometry, indices and materials, exactly."""
    if [o.name for o in a.objects] != [o.name for o in b.objects]:
        return False
    for x, y in zip(a.objects, b.objects, strict=True):
        if not (
            np.array_equal(x.vertices, y.vertices)
            and np.array_equal(x.normals, y.normals)
            and np.array_equal(x.indices, y.indices)
        ):
            return False
        if [(m.faces, m.rgba) for m in x.materials] != [(m.faces, m.rgba) for m in y.materials]:
            return False
    return True


__all__ = [
    "MAX_META_BYTES",
    "META_VERSION",
    "MetaMaterial",
    "MetaModel",
    "MetaObject",
    "apply_diff",
    "diff_meta",
    "flat_object",
    "format_meta",
    "load_meta",
    "mesh_to_meta",
    "meshes_equal",
    "model_to_meta",
    "parse_meta",
    "read_meta",
    "write_meta",
]
