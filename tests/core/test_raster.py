"""The CPU rasterizer: coverage against the exact triangle area, the z-buffer, culling."""

from __future__ import annotations

import numpy as np
import pytest

from cgvr.core.raster import rasterize


def test_rasterizer_coverage_matches_the_triangle_area() -> None:
    xy = np.array([[10.0, 10.0], [90.0, 20.0], [30.0, 85.0]])
    img = rasterize(
        xy,
        np.ones(3),
        np.ones((3, 3)),
        np.array([[0, 1, 2]]),
        np.zeros((100, 100, 3)),
        supersample=4,
    )
    (ax, ay), (bx, by) = xy[1] - xy[0], xy[2] - xy[0]
    area = 0.5 * abs(ax * by - ay * bx)
    assert img[..., 0].sum() / 255.0 == pytest.approx(area, rel=0.01)


def test_z_buffer_keeps_the_nearer_triangle() -> None:
    xy = np.array([[0, 0], [50, 0], [0, 50], [0, 0], [50, 0], [0, 50]], dtype=float)
    col = np.array([[1, 0, 0]] * 3 + [[0, 0, 1]] * 3, dtype=float)
    depth = np.array([5, 5, 5, 2, 2, 2], dtype=float)
    img = rasterize(xy, depth, col, np.array([[0, 1, 2], [3, 4, 5]]), np.zeros((50, 50, 3)))
    assert tuple(img[10, 10]) == (0, 0, 255)


def test_back_faces_are_culled_only_when_asked() -> None:
    """Counter-clockwise as the viewer sees it (y up) is the front, as in glTF/OpenGL: in image
    coordinates (y down) that is a clockwise list of pixels."""
    front = np.array([[10.0, 40.0], [40.0, 40.0], [10.0, 10.0]])  # CCW on screen with y up
    back = front[::-1].copy()
    white, black = np.ones((3, 3)), np.zeros((50, 50, 3))
    tri = np.array([[0, 1, 2]])
    for xy, kept in ((front, True), (back, False)):
        culled = rasterize(xy, np.ones(3), white, tri, black, cull_back=True)
        assert (culled.sum() > 0) == kept
        assert rasterize(xy, np.ones(3), white, tri, black).sum() > 0


def test_background_shape_is_checked() -> None:
    with pytest.raises(ValueError, match="background"):
        rasterize(
            np.zeros((3, 2)), np.ones(3), np.ones((3, 3)), np.array([[0, 1, 2]]), np.zeros((5, 5))
        )
