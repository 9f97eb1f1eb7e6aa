"""The paper's method (§3.2–§3.4) and its adaptive step, over plain arrays.

* :func:`normalize_points` — §3.2's "scaled to 256×256", done as a similarity alignment on the
  eye centres;
* :func:`train_templates` — one template a class: the mean of its normalized training points;
* :func:`classify` — the seven summed point distances (Table 2), nearest wins (§3.4), and a
  confidence from the margin;
* :func:`adapt_templates` — the templates refined for one person from a few labelled frames.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cgvr.core.errors import FileFormatError, InputError
from cgvr.core.io import read_text_limited, write_text_atomic
from cgvr.expression.points import N_CANONICAL, eye_anchors, point_set

#: the seven classes, in the order of the paper's Table 2 columns
CLASSES: tuple[str, ...] = (
    "anger",
    "disgust",
    "fear",
    "happiness",
    "neutral",
    "sadness",
    "surprise",
)

#: the normalized frame (§3.2): 256×256, eye centres at fixed places on one horizontal line
SIZE = 256.0
EYE_LEFT_AT = np.array([88.0, 104.0])
EYE_RIGHT_AT = np.array([168.0, 104.0])

TEMPLATES_FORMAT = "cgvr-expression-templates"
TEMPLATES_VERSION = 2  # 2: eye centres = midpoints of the eye corners (1: lid-contour means)


def check_label(label: str) -> str:
    """A class name in canonical spelling (``happy`` and ``angry`` etc. accepted)."""
    aliases = {
        "happy": "happiness", "smiling": "happiness", "smile": "happiness", "angry": "anger",
        "sad": "sadness", "surprised": "surprise", "fearful": "fear", "afraid": "fear",
        "disgusted": "disgust",
    }  # fmt: skip
    name = aliases.get(label.strip().lower(), label.strip().lower())
    if name not in CLASSES:
        raise InputError(f"unknown expression {label!r}; use one of {', '.join(CLASSES)}")
    return name


def similarity_to_frame(points68: np.ndarray) -> np.ndarray:
    """The 2×3 similarity (rotation, uniform scale, translation) that puts the two eye centres
    (:func:`~cgvr.expression.points.eye_anchors`: the midpoints of the eye corners) at
    :data:`EYE_LEFT_AT` / :data:`EYE_RIGHT_AT` of the 256×256 frame."""
    a, b = eye_anchors(points68)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise InputError("the eye points are missing: cannot normalize this face")
    src = b - a
    dst = EYE_RIGHT_AT - EYE_LEFT_AT
    n = float(src @ src)
    if n < 1e-12:
        raise InputError("the two eye centres coincide: not a usable face")
    # complex-number view: z_dst = s·e^{iθ}·z_src  →  (c, s) = dst / src
    c = (src[0] * dst[0] + src[1] * dst[1]) / n
    s = (src[0] * dst[1] - src[1] * dst[0]) / n
    r = np.array([[c, -s], [s, c]])
    t = EYE_LEFT_AT - r @ a
    return np.hstack([r, t[:, None]])


def normalize_points(points: np.ndarray) -> np.ndarray:
    """Canonical points ``(68, 2)`` (or a batch ``(n, 68, 2)``) in the 256×256 frame (§3.2).

    The paper scales every image to 256×256 before placing its points. Scaling the picture alone
    keeps where the face sits in it, how large it is and how the head is rolled, and all of that
    would then count in the summed point distances as if it were expression. Mapping the two eye
    centres onto fixed places by a similarity transform (rotation + uniform scale + translation)
    removes exactly those, keeps the face's shape (angles and ratios) and still lands every face
    in the paper's 256×256 frame. The eye centre is the midpoint of the eye's two corners, which
    expressions leave in place; the lid points move with AU5/AU6/AU7 and would drag the frame.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 3:
        return np.stack([normalize_points(q) for q in p])
    if p.shape != (N_CANONICAL, 2):
        raise InputError(f"expected canonical (68, 2) points, got shape {p.shape}")
    m = similarity_to_frame(p)
    return p @ m[:, :2].T + m[:, 2]


@dataclass
class Templates:
    """One template a class (§3.3): ``means[class]`` is ``(k, 2)`` over ``indices``."""

    point_set: str
    indices: tuple[int, ...]
    means: dict[str, np.ndarray]
    counts: dict[str, int]
    weights: np.ndarray | None = None  # per-point weights (None = the paper's equal weights)
    source: str = ""  # what the points came from (detector / annotation scheme)
    profile: dict[str, object] = field(default_factory=dict)  # adaptation record

    @property
    def classes(self) -> tuple[str, ...]:
        return tuple(c for c in CLASSES if c in self.means)

    def to_dict(self) -> dict[str, object]:
        return {
            "format": TEMPLATES_FORMAT,
            "version": TEMPLATES_VERSION,
            "point_set": self.point_set,
            "indices": list(self.indices),
            "source": self.source,
            "frame": {
                "size": SIZE,
                "eye_left": EYE_LEFT_AT.tolist(),
                "eye_right": EYE_RIGHT_AT.tolist(),
                "eye_centre": "midpoint of the eye corners",
            },
            "counts": dict(self.counts),
            "weights": None if self.weights is None else np.round(self.weights, 6).tolist(),
            "templates": {c: np.round(self.means[c], 4).tolist() for c in self.classes},
            "profile": self.profile,
        }

    def save(self, path: str | Path) -> None:
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1) + "\n")

    def fingerprint(self) -> str:
        blob = json.dumps({c: np.round(self.means[c], 3).tolist() for c in self.classes})
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def templates_from_dict(doc: object, *, where: str = "templates") -> Templates:
    """Read what :meth:`Templates.to_dict` wrote; every defect named."""
    if not isinstance(doc, dict) or doc.get("format") != TEMPLATES_FORMAT:
        raise FileFormatError(f"{where} is not a cgvr expression templates file")
    if doc.get("version") == 1:
        raise FileFormatError(
            f"{where} was made by an older cgvr (version 1 normalized on the lid contour): "
            "retrain it with `cgvr expression train` (or re-adapt the profile)"
        )
    if doc.get("version") != TEMPLATES_VERSION:
        raise FileFormatError(f"{where}: unsupported templates version {doc.get('version')!r}")
    try:
        name = str(doc["point_set"])
        indices = tuple(int(i) for i in doc["indices"])
        expected = point_set(name)
        if indices != expected:
            raise FileFormatError(
                f"{where}: its point indices do not match the {name!r} point set "
                "(templates from another point scheme?)"
            )
        means = {}
        for c, v in dict(doc["templates"]).items():
            arr = np.asarray(v, dtype=np.float64)
            if arr.shape != (len(indices), 2) or not np.all(np.isfinite(arr)):
                raise FileFormatError(
                    f"{where}: template {c!r} has shape {arr.shape}, need ({len(indices)}, 2)"
                )
            means[check_label(c)] = arr
        w = doc.get("weights")
        weights = None if w is None else np.asarray(w, dtype=np.float64)
        if weights is not None and weights.shape != (len(indices),):
            raise FileFormatError(f"{where}: weights need {len(indices)} values")
        counts = {check_label(k): int(v) for k, v in dict(doc.get("counts", {})).items()}
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        if isinstance(exc, InputError):
            raise
        raise FileFormatError(f"{where}: malformed templates ({exc})") from None
    if len(means) < 2:
        raise FileFormatError(f"{where}: needs templates for at least two classes")
    return Templates(
        name,
        indices,
        means,
        counts,
        weights,
        str(doc.get("source", "")),
        dict(doc.get("profile") or {}),
    )


def load_templates(path: str | Path) -> Templates:
    """Templates (or an adapted profile) from a JSON file."""
    text = read_text_limited(path, 16 * 1024 * 1024)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"{path} is not JSON ({exc.msg} at line {exc.lineno})") from None
    return templates_from_dict(doc, where=str(path))


def _stack(points: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (N_CANONICAL, 2):
        raise InputError(f"expected canonical points of shape (n, 68, 2), got {arr.shape}")
    return arr


def train_templates(
    samples: Iterable[tuple[np.ndarray, str]],
    *,
    points: str = "basic",
    source: str = "",
    normalized: bool = False,
) -> Templates:
    """Per-class mean of the training faces' normalized points (§3.3, Fig. 1's training set).

    ``samples``: (canonical (68, 2) points, label) pairs; the paper used 5 (TFEID) or 1 (JAFFE)
    image a class. ``normalized=True`` when the points are already in the 256×256 frame.
    """
    idx = point_set(points)
    buckets: dict[str, list[np.ndarray]] = {}
    for pts, label in samples:
        name = check_label(label)
        q = np.asarray(pts, dtype=np.float64) if normalized else normalize_points(pts)
        buckets.setdefault(name, []).append(q[list(idx)])
    if len(buckets) < 2:
        raise InputError("training needs labelled faces of at least two expressions")
    means: dict[str, np.ndarray] = {}
    for c, lst in buckets.items():
        arr = np.stack(lst)
        if np.isnan(arr).all(axis=0).any():
            raise InputError(
                f"the {points!r} point set needs points the training landmarks lack (class {c}): "
                "use --points basic for annotations without a face contour"
            )
        means[c] = np.nanmean(arr, axis=0)
    counts = {c: len(v) for c, v in buckets.items()}
    return Templates(points, idx, means, counts, None, source)


@dataclass(frozen=True)
class Classification:
    """The result for one face: the label, the seven summed distances, the margin confidence."""

    label: str
    distances: dict[str, float]
    confidence: float
    method: str = "template"

    def to_dict(self) -> dict[str, object]:
        return {
            "label": self.label,
            "confidence": round(self.confidence, 4),
            "distances": {k: round(v, 3) for k, v in self.distances.items()},
            "method": self.method,
        }


def template_distances(normalized: np.ndarray, templates: Templates) -> np.ndarray:
    """Summed point distances ``(n, classes)``: Σ_i w_i ‖p_i − t_{c,i}‖ (§3.3; w_i = 1 there).

    Points missing in the input (NaN) are left out of every class's sum alike."""
    q = _stack(normalized)[:, list(templates.indices)]  # (n, k, 2)
    t = np.stack([templates.means[c] for c in templates.classes])  # (C, k, 2)
    d = np.linalg.norm(q[:, None] - t[None], axis=-1)  # (n, C, k)
    w = np.ones(len(templates.indices)) if templates.weights is None else templates.weights
    d = np.where(np.isnan(d), 0.0, d)
    return d @ w


def margin_confidence(distances: np.ndarray) -> np.ndarray:
    """(d₂ − d₁) / d₂ for the two smallest distances: 0 = a tie, → 1 = far from the runner-up."""
    d = np.sort(np.asarray(distances, dtype=np.float64), axis=-1)
    return np.where(d[..., 1] > 0, (d[..., 1] - d[..., 0]) / np.maximum(d[..., 1], 1e-12), 0.0)


def classify(
    points: np.ndarray, templates: Templates, *, normalized: bool = False
) -> Classification:
    """Nearest template wins (§3.4). ``points``: one face's canonical (68, 2) points."""
    q = np.asarray(points, dtype=np.float64) if normalized else normalize_points(points)
    d = template_distances(q, templates)[0]
    classes = templates.classes
    return Classification(
        classes[int(np.argmin(d))],
        {c: float(v) for c, v in zip(classes, d, strict=True)},
        float(margin_confidence(d)),
        "template" if templates.weights is None else "weighted",
    )


def classify_many(normalized: np.ndarray, templates: Templates) -> tuple[list[str], np.ndarray]:
    """Labels and distances for a batch of normalized faces (evaluation)."""
    d = template_distances(normalized, templates)
    return [templates.classes[i] for i in np.argmin(d, axis=1)], d


def adapt_templates(
    templates: Templates,
    frames: Iterable[tuple[np.ndarray, str]],
    *,
    prior: float = 2.0,
    normalized: bool = False,
    name: str = "",
) -> Templates:
    """Templates refined for one person from a few labelled frames (the adaptive step).

    The update, for frames x_k (normalized) with labels c_k:

    1. identity shift δ = mean_k (x_k − T_{c_k}): how this person's face differs from the
       training faces whatever the expression (eye shape, mouth width, brow height); every
       template moves by δ, also those of classes the person did not show;
    2. per shown class, a MAP mean with the shifted template as prior worth ``prior`` frames:
       T'_c = (prior · (T_c + δ) + Σ_{c_k = c} x_k) / (prior + n_c).

    With no frames the templates are unchanged; as n_c grows T'_c → the person's own mean.
    """
    buckets: dict[str, list[np.ndarray]] = {}
    idx = list(templates.indices)
    for pts, label in frames:
        q = np.asarray(pts, dtype=np.float64) if normalized else normalize_points(pts)
        c = check_label(label)
        if c not in templates.means:
            raise InputError(f"the templates have no {c!r} class to adapt")
        buckets.setdefault(c, []).append(q[idx])
    if not buckets:
        raise InputError("adaptation needs at least one labelled frame")
    if prior < 0:
        raise InputError("the prior weight must be ≥ 0")
    resid = [x - templates.means[c] for c, xs in buckets.items() for x in xs]
    delta = np.nanmean(np.stack(resid), axis=0)
    delta = np.where(np.isnan(delta), 0.0, delta)
    means = {}
    for c in templates.classes:
        shifted = templates.means[c] + delta
        xs = buckets.get(c, [])
        if xs:
            sx = np.nansum(np.stack(xs), axis=0)
            means[c] = (prior * shifted + sx) / (prior + len(xs))
        else:
            means[c] = shifted
    counts = {c: len(v) for c, v in buckets.items()}
    profile = {
        "name": name,
        "base": templates.fingerprint(),
        "prior": prior,
        "frames": counts,
        "rule": "T'_c = (prior*(T_c+delta) + sum x_k) / (prior + n_c), delta = mean(x_k - T_{c_k})",
    }
    return Templates(templates.point_set, templates.indices, means, dict(templates.counts),
                     templates.weights, templates.source, profile)  # fmt: skip


def learn_point_weights(
    normalized: np.ndarray, labels: Sequence[str], templates: Templates
) -> np.ndarray:
    """Per-point weights (beyond the paper): a Fisher ratio per point.

    w_i ∝ (spread of the class means at point i) / (mean spread of the training faces around
    their own class mean at point i); points that move with expression and little with identity
    weigh more. Normalized to mean 1 so distances stay on the paper's scale."""
    q = _stack(normalized)[:, list(templates.indices)]
    lab = [check_label(x) for x in labels]
    t = np.stack([templates.means[c] for c in templates.classes])
    between = np.linalg.norm(t - t.mean(axis=0), axis=-1).mean(axis=0)  # (k,)
    within = np.zeros(len(templates.indices))
    for c in templates.classes:
        sel = np.array([x == c for x in lab])
        if sel.any():
            within += np.nanmean(np.linalg.norm(q[sel] - templates.means[c], axis=-1), axis=0)
    within /= len(templates.classes)
    w = between / np.maximum(within, 1e-6)
    return w / w.mean()


def with_weights(templates: Templates, weights: np.ndarray) -> Templates:
    return Templates(templates.point_set, templates.indices, dict(templates.means),
                     dict(templates.counts), np.asarray(weights, float), templates.source,
                     dict(templates.profile))  # fmt: skip
