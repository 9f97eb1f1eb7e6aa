"""A CPU rasterizer for a lit picture of the globe (z-buffer, Gouraud-shaded vertex colours).

The camera orbits the planet: ``yaw`` (degrees about the planet's +z axis) and ``pitch``
(degrees above the equator) place it at ``distance`` radii, looking at the centre with +z up;
perspective projection with a ``fov`` in degrees. A directional light from ``light`` (a vector
in camera space: +x right, +y up, +z towards the viewer) plus ambient; supersampling for clean
edges. Sequential Numba loop over faces (back faces culled).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from cgvr.core.errors import InputError, TooLargeError
from cgvr.core.io import write_bytes_atomic
from cgvr.core.mesh import compute_vertex_normals
from cgvr.core.raster import rasterize

MAX_RENDER_SIZE = 4096


@dataclass(frozen=True)
class View:
    """Camera and light for :func:`render_globe`."""

    yaw: float = 30.0
    pitch: float = 20.0
    distance: float = 3.2
    fov: float = 40.0
    light: tuple[float, float, float] = (-0.5, 0.6, 0.8)
    ambient: float = 0.25
    background: tuple[int, int, int] = (8, 10, 20)

    def __post_init__(self) -> None:
        for name in ("yaw", "pitch", "distance", "fov", "ambient"):
            if not math.isfinite(float(getattr(self, name))):
                raise InputError(f"view {name} must be a finite number")
        if not -90.0 <= self.pitch <= 90.0:
            raise InputError(f"view pitch must be in [-90, 90] degrees, got {self.pitch}")
        if self.distance <= 1.2:
            raise InputError(
                f"view distance must be more than 1.2 planet radii, got {self.distance}"
            )
        if not 5.0 <= self.fov <= 120.0:
            raise InputError(f"view fov must be in [5, 120] degrees, got {self.fov}")
        if not 0.0 <= self.ambient <= 1.0:
            raise InputError(f"ambient must be in [0, 1], got {self.ambient}")


def camera_matrix(view: View) -> np.ndarray:
    """World → camera rotation (rows: right, up, back) and the eye position, as a 3x4."""
    yaw, pitch = math.radians(view.yaw), math.radians(view.pitch)
    back = np.array(
        [math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)]
    )
    world_up = np.array([0.0, 0.0, 1.0])
    right = np.cross(world_up, back)
    if np.linalg.norm(right) < 1e-9:
        right = np.array([0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    eye = back * view.distance
    return np.column_stack([np.stack([right, up, back]), -np.stack([right, up, back]) @ eye])


def render_globe(
    vertices: np.ndarray,
    faces: np.ndarray,
    colors: np.ndarray,
    *,
    size: int = 768,
    view: View | None = None,
    supersample: int = 2,
    normals: np.ndarray | None = None,
) -> np.ndarray:
    """Render the coloured mesh; returns an RGB uint8 image ``(size, size, 3)``."""
    if not isinstance(size, int) or isinstance(size, bool) or size < 16:
        raise InputError(f"render size must be an integer of at least 16 pixels, got {size!r}")
    if size > MAX_RENDER_SIZE:
        raise TooLargeError(f"render size {size} is above the maximum {MAX_RENDER_SIZE}")
    view = view or View()
    ss = max(1, int(supersample))
    n = size * ss
    m = camera_matrix(view)
    cam = vertices @ m[:, :3].T + m[:, 3]
    nrm = normals if normals is not None else compute_vertex_normals(vertices, faces)
    ncam = nrm @ m[:, :3].T
    light = np.asarray(view.light, dtype=np.float64)
    light = light / np.linalg.norm(light)
    lambert = np.clip(ncam @ light, 0.0, 1.0)
    shade = colors[:, :3] * (view.ambient + (1.0 - view.ambient) * lambert)[:, None]
    f = 0.5 * n / math.tan(math.radians(view.fov) / 2.0)
    zc = -cam[:, 2]  # distance in front of the camera
    sx = size / 2.0 + (f / ss) * cam[:, 0] / zc
    sy = size / 2.0 - (f / ss) * cam[:, 1] / zc  # image rows go down
    background = np.broadcast_to(np.asarray(view.background) / 255.0, (size, size, 3))
    return rasterize(
        np.stack([sx, sy], 1), zc, shade, faces, background, supersample=ss, cull_back=True
    )


def write_render(path: str | Path, image: np.ndarray) -> Path:
    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    target = Path(path)
    write_bytes_atomic(target, buf.getvalue())
    return target


__all__ = ["MAX_RENDER_SIZE", "View", "camera_matrix", "render_globe", "write_render"]
