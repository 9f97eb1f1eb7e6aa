"""Gesture phases: the annotation file, automatic annotation from wrist kinematics, strength.

The paper labels its database by hand (§3.2.1); users won't, so when no annotation file sits
beside a BVH the phases are found from the hands' kinematics: speed minima and still stretches
are phase boundaries, a gestural phrase runs from leaving the rest pose to returning to it, its
stroke is the highest-effort movement (peak speed² / path length, which is proportional to the
peak acceleration of a minimum-jerk movement: strokes are short and sharp), the hold is the still
stretch after it, and the apex is the stroke's frame of maximum extension (farthest from where
the stroke began). Every threshold is in :class:`AnnotateParams`.

Strength (§3.3.2): FMDistance-style (Onuma et al. 2008) kinetic energy of the stroke — the
mass-weighted mean squared speed of the upper-body joints relative to the root — normalized to
[0, 1] over the phrases of the database (or of the graph).
"""

from __future__ import annotations

import itertools
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from cgvr.core.errors import FileFormatError, InputError
from cgvr.core.exchange.bvh import read_bvh
from cgvr.core.io import read_text_limited, write_text_atomic
from cgvr.core.skeleton import Motion, Skeleton, forward_kinematics, slice_frames, world_positions
from cgvr.core.transforms import FloatArray
from cgvr.gesture.types import PHASES, GesturalPhrase, GestureDatabase, Phase

ANNOTATION_FORMAT = "cgvr-gestures"
ANNOTATION_VERSION = 1
ANNOTATION_SUFFIX = ".gestures.json"
CSV_SUFFIX = ".gestures.csv"
#: The columns of the CSV annotation, one row per phase (see :func:`annotation_csv`).
CSV_COLUMNS = ("gesture_id", "phase", "start", "end", "apex")


@dataclass(frozen=True)
class AnnotateParams:
    """Thresholds of the automatic annotation (lengths in metres, speeds in m/s, times in s).

    * ``hands`` — the end effectors followed (first match by name; ``Left*``/``Right*`` wrists
      are looked up when absent);
    * ``smooth`` — Gaussian smoothing of the wrist paths (frames);
    * ``still_speed`` — below it a hand is still (a hold, or rest);
    * ``min_hold`` — the shortest still stretch that counts as a hold or a rest;
    * ``rest_distance`` — a hand closer than this to its rest position is at rest;
    * ``min_prominence`` — speed minima shallower than this fraction of the 95th-percentile
      speed are not phase boundaries;
    * ``stroke_speed`` — a phrase needs a movement with at least this peak speed (its stroke);
    * ``return_fraction`` — a movement that ends below this fraction of its start's distance
      from rest, followed by one moving away, ends a phrase (consecutive phrases without rest).
    """

    hands: tuple[str, ...] = ("LeftHand", "RightHand")
    smooth: float = 1.0
    still_speed: float = 0.08
    min_hold: float = 0.1
    rest_distance: float = 0.07
    min_prominence: float = 0.1
    stroke_speed: float = 0.35
    return_fraction: float = 0.6

    def __post_init__(self) -> None:
        for name in (
            "smooth",
            "still_speed",
            "min_hold",
            "rest_distance",
            "min_prominence",
            "stroke_speed",
            "return_fraction",
        ):
            v = float(getattr(self, name))
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"annotation parameter {name} must be a number >= 0, got {v}")
        if not self.hands:
            raise InputError("annotation needs at least one hand joint name")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hands"] = list(self.hands)
        return d


# ----------------------------------------------------------------------------- kinematics

_MASS = (  # de Leva (1996) segment mass fractions, by joint-name fragment (first match wins)
    ("thumb", 0.0005),
    ("index", 0.0005),
    ("finger", 0.0005),
    ("hand", 0.006),
    ("forearm", 0.016),
    ("arm", 0.027),
    ("head", 0.069),
    ("neck", 0.012),
    ("spine", 0.16),
    ("back", 0.12),
    ("shoulder", 0.01),
)
_LEG_WORDS = ("leg", "foot", "toe", "hip", "thigh", "knee", "ankle", "shin", "calf")


def segment_masses(skeleton: Skeleton) -> FloatArray:
    """``(J,)`` mass fractions of the upper-body segments (legs and root 0), for the energy."""
    out = np.zeros(skeleton.num_joints)
    for j, name in enumerate(skeleton.names):
        low = name.lower()
        if j == 0 or any(w in low for w in _LEG_WORDS):
            continue
        for frag, m in _MASS:
            if frag in low:
                out[j] = m
                break
    return out


def hand_joints(skeleton: Skeleton, names: tuple[str, ...]) -> list[int]:
    """Indices of the hand joints: ``names`` present in the skeleton, else wrist-like joints."""
    found = [skeleton.names.index(n) for n in names if n in skeleton.names]
    if found:
        return found
    for side in ("left", "right"):
        for j, n in enumerate(skeleton.names):
            low = n.lower()
            sided = side in low or low.startswith(side[0])
            if sided and ("hand" in low or "wrist" in low) and "finger" not in low:
                found.append(j)
                break
    if not found:
        raise InputError(
            f"no hand joints found (looked for {', '.join(names)} and *hand/*wrist joints); "
            "pass the wrist joint names with --hands"
        )
    return found


def _relative_positions(motion: Motion) -> FloatArray:
    """World joint positions relative to the root, in metres ``(F, J, 3)``."""
    p = world_positions(motion)
    return (p - p[:, :1]) * motion.skeleton.scale


def _chest(skeleton: Skeleton, hands: list[int]) -> int:
    """The lowest common ancestor of the hands (the chest in a humanoid)."""
    chains = []
    for h in hands:
        chain, j = [], h
        while j >= 0:
            chain.append(j)
            j = int(skeleton.parents[j])
        chains.append(chain)
    common = set(chains[0]).intersection(*chains[1:])
    return max(common) if common else 0


def _hand_positions(motion: Motion, hands: list[int]) -> FloatArray:
    """Hand positions in the frame of the chest (lowest common ancestor of the hands), metres:
    the hands' own movement, without the torso's lean or the root's sway."""
    sk = motion.skeleton
    chest = _chest(sk, hands) if len(hands) > 1 else int(max(sk.parents[hands[0]], 0))
    world = forward_kinematics(sk, motion.rotations, motion.translations)
    c = world[:, chest]
    d = world[:, hands][..., :3, 3] - c[:, None, :3, 3]
    local = np.einsum("fji,fhj->fhi", c[:, :3, :3], d)  # R^T d
    return local * sk.scale


def stroke_energy(motion: Motion, start: int, end: int) -> float:
    """FMDistance-style kinetic energy of frames ``[start, end)``: Σ m_j · mean |v_j|² (m²/s²)."""
    lo, hi = max(0, start - 1), min(motion.num_frames, end + 1)
    rel = _relative_positions(slice_frames(motion, lo, hi))
    return _energy(rel, motion.fps, segment_masses(motion.skeleton))


def _energy(rel: FloatArray, fps: float, masses: FloatArray) -> float:
    if rel.shape[0] < 2:
        return 0.0
    v = np.diff(rel, axis=0) * fps
    return float(np.sum(masses * np.mean(np.sum(v * v, axis=-1), axis=0)))


def set_strengths(phrases: list[GesturalPhrase], motions: dict[str, Motion]) -> tuple[float, float]:
    """Compute every phrase's stroke energy and its strength (min–max over ``phrases``).

    Returns the (min, max) energies used, so that a warped stroke can be re-normalized alike.
    """
    cache: dict[str, tuple[FloatArray, FloatArray]] = {}
    for gp in phrases:
        s = gp.stroke
        if s is None:
            gp.energy = 0.0
            continue
        m = motions[gp.source]
        if gp.source not in cache:
            cache[gp.source] = (_relative_positions(m), segment_masses(m.skeleton))
        rel, masses = cache[gp.source]
        lo, hi = max(0, s.start - 1), min(m.num_frames, s.end + 1)
        gp.energy = _energy(rel[lo:hi], m.fps, masses)
    energies = [gp.energy for gp in phrases if gp.stroke is not None]
    if not energies:
        return 0.0, 1.0
    lo, hi = float(min(energies)), float(max(energies))
    for gp in phrases:
        if gp.stroke is not None:
            gp.strength = normalize_energy(gp.energy, lo, hi)
    return lo, hi


def normalize_energy(energy: float | FloatArray, lo: float, hi: float) -> float | FloatArray:
    """Strength in [0, 1] of an energy given the (min, max) energies of the strokes.

    Min–max on a log scale: kinetic energy grows with the square of speed and spans decades
    between a relaxed and an aggressive beat, so a linear scale would crowd every neutral
    stroke near 0 while accent strengths spread over [0, 1].
    """
    lo, hi = np.log(max(lo, 1e-12)), np.log(max(hi, 1e-12))
    span = hi - lo
    e = np.log(np.maximum(np.asarray(energy, dtype=float), 1e-12))
    out = np.ones_like(e) if span <= 1e-12 else np.clip((e - lo) / span, 0.0, 1.0)
    return float(out) if np.ndim(out) == 0 else out


@dataclass
class Kinematics:
    """What the automatic annotation measured (for plots and diagnostics)."""

    speed: FloatArray  # (F,) max hand speed, m/s
    distance: FloatArray  # (F,) max hand distance from rest, m
    hands: list[int]
    rest_positions: FloatArray  # (H, 3)
    rest_frame: int
    boundaries: list[int]


def hand_kinematics(
    motion: Motion, params: AnnotateParams = AnnotateParams(), rest: Motion | None = None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, int]:
    """Smoothed hand positions, speeds and distances from rest; the rest frame.

    Returns ``(positions (F,H,3), speed (F,H), distance (F,H), rest_positions (H,3), rest_frame)``.
    """
    hands = hand_joints(motion.skeleton, params.hands)
    rel = _hand_positions(motion, hands)
    if params.smooth > 0 and rel.shape[0] > 3:
        from scipy.ndimage import gaussian_filter1d  # only when annotating (import ~0.3 s)

        rel = gaussian_filter1d(rel, params.smooth, axis=0, mode="nearest")
    if rel.shape[0] >= 2:
        speed = np.linalg.norm(np.gradient(rel, axis=0), axis=-1) * motion.fps
    else:
        speed = np.zeros(rel.shape[:2])
    if rest is not None and rest.num_frames:
        rest_rel = _hand_positions(slice_frames(rest, 0, 1), hands)[0]
        dist = np.linalg.norm(rel - rest_rel, axis=-1)
        rest_frame = int(np.argmin(dist.max(axis=1)))
    else:
        smax = speed.max(axis=1)
        still = np.flatnonzero(smax < params.still_speed)
        pool = still if still.size >= 3 else np.arange(rel.shape[0])
        height = rel[pool, :, 1].mean(axis=1)  # hands hang lowest at rest
        low = pool[height <= np.quantile(height, 0.25)]
        rest_rel = np.median(rel[low], axis=0)
        dist = np.linalg.norm(rel - rest_rel, axis=-1)
        rest_frame = int(low[np.argmin(dist[low].max(axis=1))])
    return rel, speed, dist, rest_rel, rest_frame


def _raw_speed(motion: Motion, params: AnnotateParams) -> FloatArray:
    """Max hand speed from central differences of the unsmoothed paths (for refinement)."""
    hands = hand_joints(motion.skeleton, params.hands)
    rel = _hand_positions(motion, hands)
    if rel.shape[0] < 2:
        return np.zeros(rel.shape[0])
    return (np.linalg.norm(np.gradient(rel, axis=0), axis=-1) * motion.fps).max(axis=1)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, end)`` runs of True."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(
        zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=False)
    )


def annotate_motion(
    motion: Motion,
    params: AnnotateParams = AnnotateParams(),
    rest: Motion | None = None,
    name: str = "gp",
    source: str = "",
    diagnostics: dict | None = None,
) -> list[GesturalPhrase]:
    """Gestural phrases and their phases found from the hands' kinematics (see the module doc).

    ``rest`` (one frame) fixes the rest pose; by default it is estimated (the hands' lowest
    still position). Strengths are left 0 (they are normalized over a database: see
    :func:`set_strengths`). ``diagnostics`` (a dict) receives the :class:`Kinematics`.
    """
    n = motion.num_frames
    if n < 4:
        return []
    rel, speed_h, dist_h, rest_rel, rest_frame = hand_kinematics(motion, params, rest)
    s = speed_h.max(axis=1)
    dist = dist_h.max(axis=1)
    fps = motion.fps
    min_hold = max(2, round(params.min_hold * fps))
    still_runs = [(a, b) for a, b in _runs(s < params.still_speed) if b - a >= min_hold]
    p95 = float(np.percentile(s, 95)) if n else 0.0
    from scipy.signal import find_peaks  # 1–2 s to import: only when annotating

    minima, _ = find_peaks(-s, prominence=max(params.min_prominence * p95, 1e-9))
    cuts = {0, n}
    in_still = np.zeros(n, bool)
    for a, b in still_runs:
        cuts.update((a, b))
        in_still[a:b] = True
    raw = _raw_speed(motion, params)
    for m in minima:
        if in_still[m]:
            continue
        lo, hi = max(1, m - 2), min(n - 1, m + 3)  # refine on the unsmoothed speed
        cuts.add(int(lo + np.argmin(raw[lo:hi])) if hi > lo else int(m))
    bounds = sorted(cuts)
    units = []
    for a, b in itertools.pairwise(bounds):
        if b <= a:
            continue
        still = bool(in_still[a:b].all()) or float(s[a:b].max()) < params.still_speed
        at_rest = still and float(dist[a:b].mean()) < params.rest_distance
        if not still and float(dist[a:b].max()) < params.rest_distance:
            at_rest = still = True  # fidgets at rest
        path = float(np.sum(s[a:b])) / fps
        peak = float(s[a:b].max())
        units.append(
            {
                "a": a,
                "b": b,
                "still": still,
                "rest": at_rest,
                "peak": peak,
                "effort": peak * peak / max(path, 1e-6),
                "d0": float(dist[a]),
                "d1": float(dist[b - 1]),
            }
        )
    # group into phrases: runs of units off rest, split where a return is followed by a departure
    groups: list[list[dict]] = []
    cur: list[dict] = []
    for i, u in enumerate(units):
        if u["rest"]:
            if cur:
                groups.append(cur)
            cur = []
            continue
        cur.append(u)
        nxt = units[i + 1] if i + 1 < len(units) else None
        if (
            nxt is not None
            and not nxt["still"]
            and not nxt["rest"]
            and any(x["peak"] >= params.stroke_speed and not x["still"] for x in cur)
            and (
                (  # a return towards rest, then a departure
                    u["d1"] < params.return_fraction * max(x["d0"] for x in cur)
                    and nxt["d1"] > nxt["d0"]
                )
                or (  # a hold, then a movement that does not head for rest: the next beat
                    u["still"]
                    and not nxt["still"]
                    and nxt["d1"] >= params.return_fraction * nxt["d0"]
                )
            )
        ):
            groups.append(cur)
            cur = []
    if cur:
        groups.append(cur)
    trimmed = []
    for g in groups:  # a phrase starts when the hands start moving
        while g and g[0]["still"]:
            g = g[1:]
        if g:
            trimmed.append(g)
    groups = trimmed
    phrases: list[GesturalPhrase] = []
    for g in groups:
        moving = [k for k, u in enumerate(g) if not u["still"]]
        strong = [k for k in moving if g[k]["peak"] >= params.stroke_speed]
        if not strong:
            continue
        cands = list(strong)
        # the departure from rest is the preparation, the return to rest the retraction
        first, last = moving[0], moving[-1]
        if len(cands) > 1 and cands[0] == first and g[first]["d1"] > g[first]["d0"]:
            cands = cands[1:]
        peak_d = max(max(u["d0"], u["d1"]) for u in g)
        if len(cands) > 1 and cands[-1] == last and g[last]["d1"] < params.return_fraction * peak_d:
            cands = cands[:-1]
        ks = max(cands, key=lambda k: g[k]["effort"])
        while len(g) > ks + 1 and g[-1]["still"]:
            # trailing stillness after the return is not part of the phrase (a hold is)
            if all(u["still"] for u in g[ks + 1 :]):
                break
            g = g[:-1]
        phases: list[Phase] = []
        start, end = g[0]["a"], g[-1]["b"]
        s0, s1 = g[ks]["a"], g[ks]["b"]
        if s0 > start:
            phases.append(Phase("preparation", start, s0))
        kh = ks + 1
        while kh < len(g) and g[kh]["still"]:
            kh += 1
        h1 = g[kh - 1]["b"] if kh > ks + 1 else s1
        # apex: the frame of the stroke farthest from where the stroke began (dominant hand)
        seg = rel[s0:s1]
        travel = np.linalg.norm(seg - seg[:1], axis=-1)
        hand = int(np.argmax(travel.max(axis=0) if travel.size else [0]))
        apex = s0 + int(np.argmax(travel[:, hand]))
        phases.append(Phase("stroke", s0, s1, apex=apex))
        if h1 > s1:
            phases.append(Phase("hold", s1, h1))
        if end > h1:
            phases.append(Phase("retraction", h1, end))
        phrases.append(GesturalPhrase(f"{name}_{len(phrases):03d}", source, start, end, phases))
    if diagnostics is not None:
        diagnostics["kinematics"] = Kinematics(
            s, dist, hand_joints(motion.skeleton, params.hands), rest_rel, rest_frame, bounds
        )
    return phrases


# ----------------------------------------------------------------------------- files


def annotation_path_for(bvh_path: str | os.PathLike[str]) -> Path:
    """``DB.bvh`` → ``DB.gestures.json`` (the annotation file written beside a BVH)."""
    p = Path(bvh_path)
    return p.with_name(p.stem + ANNOTATION_SUFFIX)


def find_annotation(bvh_path: str | os.PathLike[str]) -> Path | None:
    """The annotation beside ``DB.bvh``: ``DB.gestures.json``, else ``DB.gestures.csv``."""
    p = Path(bvh_path)
    for suffix in (ANNOTATION_SUFFIX, CSV_SUFFIX):
        q = p.with_name(p.stem + suffix)
        if q.is_file():
            return q
    return None


def annotation_csv(doc: dict) -> str:
    """The CSV form of an annotation document: comment lines ``# format: cgvr-gestures``,
    ``# version: 1``, ``# frames: N``, ``# fps: F``, ``# rest_frame: R``, ``# bvh: NAME``, then
    a header row ``gesture_id,phase,start,end,apex`` and one row per phase, in order: the
    gestural phrase's id (its name; rows with the same id form one phrase), the phase kind
    (``preparation``, ``stroke``, ``hold``, ``retraction``), its first frame and its end frame
    (0-based, exclusive), and for strokes the apex frame (empty for other phases)."""
    lines = [f"# format: {ANNOTATION_FORMAT}", f"# version: {ANNOTATION_VERSION}"]
    for key in ("frames", "fps", "rest_frame", "bvh"):
        if doc.get(key) is not None:
            lines.append(f"# {key}: {doc[key]}")
    lines.append(",".join(CSV_COLUMNS))
    for gp in doc["phrases"]:
        name = str(gp["name"]).replace(",", "_").replace("\n", " ")
        for ph in gp["phases"]:
            apex = "" if ph.get("apex") is None else str(ph["apex"])
            lines.append(f"{name},{ph['kind']},{ph['start']},{ph['end']},{apex}")
    return "\n".join(lines) + "\n"


def parse_annotation_csv(text: str, where: object = "annotation") -> dict:
    """The annotation document of a CSV written by :func:`annotation_csv` (or by hand, or a
    spreadsheet: the comment lines are optional; columns may come in any order, extra columns
    are ignored). Every problem is one FileFormatError naming the row."""
    import csv

    def bad(msg: str) -> FileFormatError:
        return FileFormatError(msg, path=where)

    header: dict = {"format": ANNOTATION_FORMAT, "version": ANNOTATION_VERSION}
    rows: list[tuple[int, str]] = []
    for no, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            key, sep, value = stripped[1:].partition(":")
            key, value = key.strip().lower(), value.strip()
            if sep and key in ("frames", "rest_frame"):
                try:
                    header[key] = int(value)
                except ValueError:
                    raise bad(f"line {no}: {key} must be a whole number, got {value!r}") from None
            elif sep and key == "fps":
                try:
                    header[key] = float(value)
                except ValueError:
                    raise bad(f"line {no}: fps must be a number, got {value!r}") from None
            elif sep and key == "version":
                header[key] = int(value) if value.isdigit() else value
            elif sep and key in ("format", "bvh"):
                header[key] = value
            continue
        rows.append((no, line))
    if not rows:
        raise bad(f"no header row: the CSV needs the columns {', '.join(CSV_COLUMNS)}")
    reader = csv.reader([r[1] for r in rows])
    try:
        table = list(reader)
    except csv.Error as exc:
        raise bad(f"not readable as CSV: {exc}") from None
    cols = [c.strip().lower() for c in table[0]]
    missing = [c for c in CSV_COLUMNS if c not in cols and c != "apex"]
    if missing:
        raise bad(
            f"missing column(s) {', '.join(missing)} (line {rows[0][0]} has {', '.join(cols)}); "
            f"the header row must name {', '.join(CSV_COLUMNS)}"
        )
    at = {c: cols.index(c) for c in CSV_COLUMNS if c in cols}
    phrases: dict[str, dict] = {}
    for (no, _), cells in zip(rows[1:], table[1:], strict=True):
        if len(cells) < len(cols):
            cells = cells + [""] * (len(cols) - len(cells))
        gid, kind = cells[at["gesture_id"]].strip(), cells[at["phase"]].strip().lower()
        if not gid:
            raise bad(f"line {no}: empty gesture_id")
        if kind not in PHASES:
            raise bad(f"line {no}: phase {kind!r} is not one of {', '.join(PHASES)}")
        nums = {}
        for c in ("start", "end", "apex"):
            raw = cells[at[c]].strip() if c in at else ""
            if c == "apex" and raw == "":
                nums[c] = None
                continue
            try:
                val = float(raw)
            except ValueError:
                raise bad(f"line {no}: {c} must be a frame number, got {raw!r}") from None
            if not np.isfinite(val) or val != int(val):
                raise bad(f"line {no}: {c} must be a whole frame number, got {raw!r}")
            nums[c] = int(val)
        if nums["apex"] is not None and kind != "stroke":
            raise bad(f"line {no}: only strokes have an apex ({kind} has {nums['apex']})")
        gp = phrases.setdefault(gid, {"name": gid, "phases": []})
        ph = {"kind": kind, "start": nums["start"], "end": nums["end"]}
        if nums["apex"] is not None:
            ph["apex"] = nums["apex"]
        gp["phases"].append(ph)
    for gp in phrases.values():
        gp["start"] = min(ph["start"] for ph in gp["phases"])
        gp["end"] = max(ph["end"] for ph in gp["phases"])
    return {**header, "phrases": list(phrases.values())}


def annotation_dict(
    phrases: list[GesturalPhrase],
    frames: int,
    fps: float,
    bvh: str | None = None,
    rest_frame: int | None = None,
) -> dict:
    """The JSON document of an annotation (see :func:`write_annotation`)."""
    return {
        "format": ANNOTATION_FORMAT,
        "version": ANNOTATION_VERSION,
        "bvh": bvh,
        "frames": int(frames),
        "fps": round(float(fps), 6),
        "rest_frame": rest_frame,
        "phrases": [
            {
                "name": gp.name,
                "start": gp.start,
                "end": gp.end,
                "phases": [p.to_dict() for p in gp.phases],
            }
            for gp in phrases
            if not gp.only_stroke and not gp.is_rest
        ],
    }


def write_annotation(
    path: str | os.PathLike[str],
    phrases: list[GesturalPhrase],
    frames: int,
    fps: float,
    bvh: str | None = None,
    rest_frame: int | None = None,
) -> Path:
    """Write the annotation file atomically: CSV when ``path`` ends in ``.csv`` (see
    :func:`annotation_csv`), else JSON.

    ``{"format": "cgvr-gestures", "version": 1, "bvh", "frames", "fps", "rest_frame",
    "phrases": [{"name", "start", "end", "phases": [{"kind", "start", "end", "apex"?}]}]}`` —
    frames are 0-based indices into the BVH's MOTION, ``end`` exclusive; ``kind`` is one of
    ``preparation``, ``stroke``, ``hold``, ``retraction``; strokes carry their ``apex`` frame.
    """
    doc = annotation_dict(phrases, frames, fps, bvh, rest_frame)
    path = Path(path)
    if path.suffix.lower() == ".csv":
        write_text_atomic(path, annotation_csv(doc))
    else:
        write_text_atomic(path, json.dumps(doc, indent=1) + "\n")
    return path


def read_annotation(
    path: str | os.PathLike[str], frames: int | None = None, source: str = ""
) -> tuple[list[GesturalPhrase], dict]:
    """Read an annotation file; returns ``(phrases, header)``.

    ``frames`` (the BVH's frame count) is checked against the file: an annotation that
    disagrees with its BVH's length is an InputError saying so.
    """
    p = Path(path)
    text = read_text_limited(p, 20 * 1024 * 1024)
    suffix = p.suffix.lower()
    if suffix == ".csv" or (suffix != ".json" and not text.lstrip().startswith(("{", "["))):
        doc = parse_annotation_csv(text, where=p)
    else:
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise FileFormatError(f"not JSON ({exc.msg} at line {exc.lineno})", path=p) from None
    return parse_annotation(doc, frames, source, where=p)


def parse_annotation(
    doc: object, frames: int | None = None, source: str = "", where: object = "annotation"
) -> tuple[list[GesturalPhrase], dict]:
    """Validate an annotation document (the dict of :func:`write_annotation`)."""

    def bad(msg: str) -> FileFormatError:
        return FileFormatError(msg, path=where)

    if not isinstance(doc, dict) or doc.get("format") != ANNOTATION_FORMAT:
        raise bad(f'not a gesture annotation (expected "format": "{ANNOTATION_FORMAT}")')
    if doc.get("version") != ANNOTATION_VERSION:
        raise bad(f"annotation version {doc.get('version')!r}; this cgvr reads version 1")
    declared = doc.get("frames")
    if declared is not None:
        try:
            declared = int(declared)
        except (TypeError, ValueError, OverflowError):
            raise bad(f'"frames" must be a whole number, got {declared!r}') from None
    if frames is not None and declared is not None and int(declared) != int(frames):
        raise bad(
            f"the annotation is for {declared} frames but the BVH has {frames}: it belongs to "
            "another file or the BVH was edited; re-run `cgvr gesture annotate`"
        )
    limit = frames if frames is not None else declared
    raw = doc.get("phrases")
    if not isinstance(raw, list):
        raise bad('"phrases" must be a list')
    phrases = []
    for i, item in enumerate(raw):
        if not isinstance(item, dict):
            raise bad(f"phrase {i} is not an object")
        try:
            start, end = int(item["start"]), int(item["end"])
            phases = [
                Phase(
                    str(ph["kind"]),
                    int(ph["start"]),
                    int(ph["end"]),
                    None if ph.get("apex") is None else int(ph["apex"]),
                )
                for ph in item["phases"]
            ]
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise bad(
                f"phrase {i}: {exc} (each needs start, end and phases with kind/start/end)"
            ) from None
        name = str(item.get("name") or f"gp_{i:03d}")
        if not phases:
            raise bad(f"phrase {i} ({name}) has no phases")
        if limit is not None and end > int(limit):
            raise bad(
                f"phrase {i} ({name}) ends at frame {end} but the BVH has {limit} frames; "
                "the annotation does not match this BVH"
            )
        if start < 0 or end <= start:
            raise bad(f"phrase {i} ({name}) has an empty or negative range [{start}, {end})")
        prev = start
        for ph in phases:
            if ph.start < prev or ph.end > end:
                raise bad(
                    f"phrase {i} ({name}): {ph.kind} [{ph.start}, {ph.end}) overlaps another "
                    f"phase or leaves the phrase [{start}, {end}); phases must be in order"
                )
            prev = ph.end
        strokes = [ph for ph in phases if ph.kind == "stroke"]
        if not strokes:
            raise bad(f"phrase {i} ({name}) has no stroke phase")
        for st in strokes:
            if st.apex is None:
                st.apex = st.end - 1
        phrases.append(GesturalPhrase(name, source, start, end, phases))
    header = {k: v for k, v in doc.items() if k != "phrases"}
    _ = PHASES
    return phrases, header


# ----------------------------------------------------------------------------- databases


def rest_from_frame(motion: Motion, frame: int) -> Motion:
    """One-frame rest pose taken from ``motion``."""
    frame = int(np.clip(frame, 0, max(motion.num_frames - 1, 0)))
    m = slice_frames(motion, frame, frame + 1)
    return Motion(m.skeleton, m.frame_time, m.rotations, m.translations)


def make_database(
    name: str,
    motion: Motion,
    phrases: list[GesturalPhrase] | None = None,
    params: AnnotateParams = AnnotateParams(),
    rest: Motion | None = None,
    source_path: str | None = None,
    rest_frame: int | None = None,
) -> GestureDatabase:
    """A database from a motion: given phrases (or automatic annotation), rest, strengths."""
    if motion.num_frames < 4:
        raise InputError(f"{source_path or name}: {motion.num_frames} frames is too short")
    if phrases is None:
        diag: dict = {}
        phrases = annotate_motion(motion, params, rest, name=name, source=name, diagnostics=diag)
        if rest is None:
            rest_frame = diag["kinematics"].rest_frame if "kinematics" in diag else 0
    if not phrases:
        raise InputError(
            f"{source_path or name}: no gestures detected (no hand movement faster than "
            f"{params.stroke_speed} m/s that leaves and returns to rest); lower the stroke "
            "speed or still-speed thresholds, or give an annotation file"
        )
    for gp in phrases:
        gp.source = name
    if rest is None:
        if rest_frame is None:
            rest_frame = hand_kinematics(motion, params)[4]
        rest = rest_from_frame(motion, rest_frame)
    set_strengths(phrases, {name: motion})
    return GestureDatabase(
        name,
        motion,
        phrases,
        rest,
        source_path,
        {"rest_frame": rest_frame, "annotate": params.to_dict()},
    )


def load_database(
    bvh_path: str | os.PathLike[str],
    annotation_path: str | os.PathLike[str] | None = None,
    params: AnnotateParams = AnnotateParams(),
    name: str | None = None,
) -> GestureDatabase:
    """A BVH gesture database with its phases: from ``annotation_path``, or ``DB.gestures.json``
    or ``DB.gestures.csv`` beside the BVH, or else from :func:`annotate_motion`."""
    bvh_path = Path(bvh_path)
    motion = read_bvh(bvh_path)
    name = name or bvh_path.stem
    ann = Path(annotation_path) if annotation_path is not None else find_annotation(bvh_path)
    if ann is not None and annotation_path is not None and not ann.is_file():
        raise InputError(f"annotation file {ann} does not exist")
    if ann is not None:
        phrases, header = read_annotation(ann, motion.num_frames, source=name)
        rf = header.get("rest_frame")
        db = make_database(
            name,
            motion,
            phrases,
            params,
            None,
            str(bvh_path),
            rest_frame=int(rf) if rf is not None else None,
        )
        db.meta["annotation"] = str(ann)
        return db
    db = make_database(name, motion, None, params, None, str(bvh_path))
    db.meta["annotation"] = "automatic"
    return db


__all__ = [
    "ANNOTATION_SUFFIX",
    "CSV_COLUMNS",
    "CSV_SUFFIX",
    "AnnotateParams",
    "Kinematics",
    "annotate_motion",
    "annotation_csv",
    "annotation_dict",
    "annotation_path_for",
    "find_annotation",
    "hand_kinematics",
    "load_database",
    "make_database",
    "normalize_energy",
    "parse_annotation",
    "parse_annotation_csv",
    "read_annotation",
    "segment_masses",
    "set_strengths",
    "stroke_energy",
    "write_annotation",
]
