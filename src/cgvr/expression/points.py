"""Point schemes and the paper's point groups (§3.3).

Every landmark source is mapped onto one canonical set: the 68 semantic points of the iBUG /
Multi-PIE 300-W markup (0-based; "left"/"right" are IMAGE-left/right, point 0 is the jaw end on
the image's left, 36 the outer corner of the eye on the image's left). The paper's two settings
are subsets of it:

* ``basic`` — eyebrows + eyes + mouth (its TFEID setting): 10 + 12 + 20 = 42 points;
* ``full``  — the same + chin and face contour (its JAFFE setting): + 17 = 59 points.

The nose (27–35) is carried in the canonical set but, as in the paper, used by neither group.

Maps into the canonical 68:

* MediaPipe face mesh (468 points): :data:`MEDIAPIPE_TO_68` — the nearest mesh vertex to each
  300-W definition (jaw line, brow upper contour, eye lid corners/midpoints, lip outer and inner
  contours); checked against the ICT-FaceKit Multi-PIE vertices on rendered faces
  (``tests/expression/test_expression_render.py``).
* London face set (FRL 189-point ``.tem``): :data:`LONDON189_TO_68`, chosen inside the FRL
  feature groups named in ``FRL189_feature_groups.json`` (mouth corners = FRL 87/93, chin =
  FRL 129, …; how, in the table's comments).
* iBUG 68-point ``.pts``: the identity.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cgvr.core.errors import InputError

N_CANONICAL = 68

#: canonical index ranges (300-W semantics)
JAW = tuple(range(0, 17))
BROW_LEFT = tuple(range(17, 22))  # image-left brow, outer → inner
BROW_RIGHT = tuple(range(22, 27))  # image-right brow, inner → outer
NOSE = tuple(range(27, 36))
EYE_LEFT = tuple(range(36, 42))  # image-left eye: outer corner, upper ×2, inner, lower ×2
EYE_RIGHT = tuple(range(42, 48))
MOUTH_OUTER = tuple(range(48, 60))  # 48 / 54 = mouth corners, 51 upper lip top, 57 lower bottom
MOUTH_INNER = tuple(range(60, 68))  # 62 / 66 inner upper / lower lip middles

GROUPS: dict[str, tuple[int, ...]] = {
    "brows": BROW_LEFT + BROW_RIGHT,
    "eyes": EYE_LEFT + EYE_RIGHT,
    "mouth": MOUTH_OUTER + MOUTH_INNER,
    "contour": JAW,
    "nose": NOSE,
}

#: the paper's two settings (§3.3): name → canonical indices, in this order
POINT_SETS: dict[str, tuple[int, ...]] = {
    "basic": GROUPS["brows"] + GROUPS["eyes"] + GROUPS["mouth"],
    "full": GROUPS["brows"] + GROUPS["eyes"] + GROUPS["mouth"] + GROUPS["contour"],
}

# MediaPipe face-mesh vertex for each canonical point (index = canonical id).
MEDIAPIPE_TO_68: tuple[int, ...] = (
    # jaw 0..16 (image-left ear level → chin 8 → image-right)
    162, 234, 93, 58, 172, 136, 149, 148, 152, 377, 378, 365, 397, 288, 323, 454, 389,
    # brows 17..21, 22..26 (upper contour)
    70, 63, 105, 66, 107, 336, 296, 334, 293, 300,
    # nose bridge 27..30, nostrils 31..35
    168, 197, 5, 4, 75, 97, 2, 326, 305,
    # eyes 36..41, 42..47
    33, 160, 158, 133, 153, 144, 362, 385, 387, 263, 373, 380,
    # outer lips 48..59
    61, 39, 37, 0, 267, 269, 291, 405, 314, 17, 84, 181,
    # inner lips 60..67
    78, 82, 13, 312, 308, 317, 14, 87,
)  # fmt: skip

# FRL-189 point for each canonical point (-1 = no FRL point of that meaning).
# Chosen within the named FRL groups (jaw_contour 125..133, eyebrow_left/right 71..86,
# eye_left/right 18..33, nose 50..70 + 179..182, mouth_outer_upper/lower 87..93 + 104..108,
# mouth_inner_upper/lower 94..103) as the group point nearest, on average over the 12 London
# neutrals, to the detector's point of that meaning; where two canonical points chose the same
# FRL point the farther one is unmapped (FRL has 9 jaw points for the 300-W's 17, 5 lower-lip
# points for 7). Closed inner lips overlap, so they follow the FRL order (94..98 upper left →
# right, 99..103 lower left → right). Because the detector chose among the group's points, the
# landmark error on this map is the detector's error on points of the same meaning, not a
# free fit.
LONDON189_TO_68: tuple[int, ...] = (
    # jaw 0..16 (only the FRL jaw_contour's 9 points)
    -1, -1, -1, 125, -1, 126, 127, 128, 129, 130, 131, -1, 132, 133, -1, -1, -1,
    # brows (outer → inner, inner → outer)
    71, 72, 73, 74, 75, 78, 79, 80, 81, 82,
    # nose bridge 27..30, nostrils 31..35
    56, 58, 59, 60, 65, 180, 55, 181, 70,
    # eyes: outer, upper, upper, inner, lower, lower
    18, 19, 21, 22, 30, 28, 23, 25, 26, 27, 33, 31,
    # outer lips: 48 corner, 49..53 upper, 54 corner, 55..59 lower
    87, 88, 89, 90, 91, 92, 93, -1, 107, 106, 105, -1,
    # inner lips: 60 corner, 61..63 upper, 64 corner, 65..67 lower
    94, 95, 96, 97, 98, 102, 101, 100,
)  # fmt: skip

SCHEMES = ("mediapipe468", "london189", "ibug68", "canonical68")


@dataclass(frozen=True)
class Landmarks:
    """One face's points in the canonical 68 (pixels, x right / y down), NaN where the source has
    no such point; ``scheme`` names where they came from."""

    points: np.ndarray  # (68, 2) float64
    scheme: str
    box: tuple[float, float, float, float] | None = None  # x0, y0, x1, y1 in the image
    raw: np.ndarray | None = field(default=None, repr=False)  # the source's own points

    def to_dict(self) -> dict[str, object]:
        return {
            "scheme": self.scheme,
            "points": [
                [None if not np.isfinite(v) else round(float(v), 2) for v in p] for p in self.points
            ],
            "box": None if self.box is None else [round(float(v), 1) for v in self.box],
        }


def to_canonical(points: np.ndarray, scheme: str) -> np.ndarray:
    """Map a source scheme's points ``(n, 2|3)`` to the canonical ``(68, 2)`` (NaN = missing)."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] < 2:
        raise InputError(f"landmarks must be an (n, 2) array, got shape {pts.shape}")
    pts = pts[:, :2]
    expected = {"mediapipe468": 468, "london189": 189, "ibug68": 68, "canonical68": 68}
    if scheme not in expected:
        raise InputError(f"unknown landmark scheme {scheme!r}; use one of {', '.join(SCHEMES)}")
    if pts.shape[0] < expected[scheme]:
        raise InputError(
            f"{scheme} landmarks need {expected[scheme]} points, got {pts.shape[0]}: "
            "is this file from another point scheme?"
        )
    if scheme in ("ibug68", "canonical68"):
        return pts[:68].copy()
    table = np.asarray(MEDIAPIPE_TO_68 if scheme == "mediapipe468" else LONDON189_TO_68)
    out = np.full((N_CANONICAL, 2), np.nan)
    ok = table >= 0
    out[ok] = pts[table[ok]]
    return out


def point_set(name: str) -> tuple[int, ...]:
    """Canonical indices of one of the paper's point sets (``basic`` or ``full``)."""
    try:
        return POINT_SETS[name]
    except KeyError:
        raise InputError(f"unknown point set {name!r}; use 'basic' or 'full'") from None


def eye_centres(points68: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Image-left and image-right eye centres: the mean of each eye's six contour points."""
    p = np.asarray(points68, dtype=np.float64)
    return np.nanmean(p[list(EYE_LEFT)], axis=0), np.nanmean(p[list(EYE_RIGHT)], axis=0)


def eye_anchors(points68: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The normalization anchors: each eye's centre as the midpoint of its two corners (canthi,
    36/39 and 42/45), falling back to :func:`eye_centres` where a corner is missing.

    The corners are tied to the bone by the canthal tendons and barely move with expression,
    whereas the lid points that :func:`eye_centres` also averages move with the upper-lid
    raiser (AU5: surprise, fear), the lid tightener (AU7: anger) and the cheek raiser (AU6:
    happiness); anchored on them, the whole normalized face would shift with those AUs."""
    p = np.asarray(points68, dtype=np.float64)
    fallback = eye_centres(p)
    out = []
    for (a, b), fb in zip(((36, 39), (42, 45)), fallback, strict=True):
        mid = (p[a] + p[b]) / 2
        out.append(mid if np.all(np.isfinite(mid)) else fb)
    return out[0], out[1]


def interocular(points68: np.ndarray) -> float:
    """Distance between the eye centres (the unit of the landmark-error figure)."""
    a, b = eye_centres(points68)
    return float(np.hypot(*(b - a)))
