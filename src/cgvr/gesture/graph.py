"""The gesture motion graph (GMG, BodySpeech §3.2.1, Fig. 3).

Nodes are gestural phrases (every annotated GP, every stroke again as an "only stroke" GP, and
the rest pose); edges join GPs that follow each other in a recording (original edges) and GPs
whose end posture is within ``s0`` of another's start posture (transition edges), by the
joint-angle distance of Lee et al. (2002), ``D = Σ_k w_k ‖log(q_a,k⁻¹ q_b,k)‖²`` with per-joint
weights (upper body 1, legs and root 0 by default, as the paper's tool). Edge weights are the
distances scaled to [0, 1] with 1 = ``s0``; each edge carries its optimal blend length (after
Wang & Bodenheimer 2008: the time the weighted joints need to cover their angular gap at
their mean angular speed in the recordings, clamped). Each blend is then checked for pops
(:func:`safe_transitions`: rendered as the synthesis renders it, the hands may not move faster
than the recordings' 95th-percentile hand speed) and lengthened, or blended into the next GP's
held first pose, until it passes; edges with no pop-free blend are dropped. Only the largest
strongly connected component is kept (Tarjan; scipy.sparse.csgraph) — no dead ends.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from cgvr.core.errors import FileFormatError, InputError
from cgvr.core.io import ZIP_ERRORS, read_bytes_limited, write_bytes_atomic
from cgvr.core.progress import ProgressFn, report
from cgvr.core.skeleton import (
    Motion,
    Skeleton,
    forward_kinematics,
    resample,
    world_positions,
)
from cgvr.core.transforms import (
    FloatArray,
    matrix_to_quat,
    quat_angle,
    quat_conjugate,
    quat_identity,
    quat_multiply,
    quat_normalize,
    quat_slerp,
    quat_to_matrix,
)
from cgvr.gesture.annotate import AnnotateParams, hand_joints, set_strengths
from cgvr.gesture.types import GesturalPhrase, GestureDatabase, Phase

PROFILE_FORMAT = "cgvr-gmg"
#: 2: edges carry ``pad_frames`` and pop-free blend lengths (version 1 files are migrated on
#: load: their blends are recomputed by :func:`safe_transitions`).
PROFILE_VERSION = 2
REST = "rest"

_LEG_WORDS = ("leg", "foot", "toe", "hip", "thigh", "knee", "ankle", "shin", "calf")
_FINGER_WORDS = ("thumb", "finger", "index", "middle", "ring", "pinky", "little")


def default_joint_weights(skeleton: Skeleton) -> dict[str, float]:
    """The paper tool's defaults: upper body 1; root, legs and fingers 0."""
    out = {}
    for j, name in enumerate(skeleton.names):
        low = name.lower()
        off = j == 0 or any(w in low for w in _LEG_WORDS) or any(w in low for w in _FINGER_WORDS)
        out[name] = 0.0 if off else 1.0
    return out


@dataclass(frozen=True)
class GraphParams:
    """Parameters of the GMG.

    * ``threshold`` — s0, the largest posture distance of a transition edge (Lee's distance:
      weighted sum of squared half-angles, rad²);
    * ``joint_weights`` — per joint name (missing names use the defaults of
      :func:`default_joint_weights`);
    * ``velocity_weight`` — ν of Lee et al.: weight of the joint-velocity difference (0 = the
      paper's posture-only similarity);
    * ``min_blend``/``max_blend`` — bounds of the optimal blend length (s);
    * ``reuse_strokes`` — add every stroke as its own "only stroke" GP (§3.2.1);
    * ``rest_seconds`` — length of the rest node's clip;
    * ``pop_check`` — give every edge the shortest blend that keeps the hands under the
      recordings' 95th-percentile speed and drop edges that have none
      (:func:`safe_transitions`); False keeps the optimal blend lengths as they are.
    """

    threshold: float = 0.08
    joint_weights: dict[str, float] | None = None
    velocity_weight: float = 0.0
    min_blend: float = 0.1
    max_blend: float = 0.5
    reuse_strokes: bool = True
    rest_seconds: float = 1.0
    pop_check: bool = True

    def __post_init__(self) -> None:
        t = float(self.threshold)
        if not (np.isfinite(t) and t > 0):
            raise InputError(f"threshold s0 must be a positive number, got {self.threshold}")
        if not 0 < self.min_blend <= self.max_blend:
            raise InputError(
                f"blend bounds must satisfy 0 < min_blend <= max_blend, got "
                f"{self.min_blend}, {self.max_blend}"
            )
        if self.velocity_weight < 0 or self.rest_seconds <= 0:
            raise InputError("velocity_weight must be >= 0 and rest_seconds > 0")
        if self.joint_weights is not None:
            for k, v in self.joint_weights.items():
                if not isinstance(k, str) or not np.isfinite(float(v)) or float(v) < 0:
                    raise InputError(f"joint weight {k!r}: {v!r} must be a number >= 0")

    def weights_for(self, skeleton: Skeleton) -> FloatArray:
        """``(J,)`` joint weights for ``skeleton`` (unknown names in the table are an error)."""
        table = default_joint_weights(skeleton)
        if self.joint_weights:
            unknown = [k for k in self.joint_weights if k not in table]
            if unknown:
                raise InputError(
                    f"joint weights name joints this skeleton lacks: {', '.join(unknown[:8])}; "
                    f"its joints are {', '.join(skeleton.names)}"
                )
            table.update({k: float(v) for k, v in self.joint_weights.items()})
        w = np.array([table[n] for n in skeleton.names])
        if not np.any(w > 0):
            raise InputError("every joint weight is 0: the posture distance would be empty")
        return w

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> GraphParams:
        known = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        return cls(**known)


@dataclass
class GraphEdge:
    """A directed edge: ``kind`` "original" (consecutive in a recording) or "transition"."""

    src: int
    dst: int
    kind: str
    distance: float
    weight: float  # distance / s0, clipped to [0, 1]
    blend_frames: int
    pad_frames: int = 0  # frames of the window in which the next GP's first pose is held

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class MotionGraph:
    """The GMG: nodes (GPs and the rest node), edges, and the motions the nodes index."""

    skeleton: Skeleton
    fps: float
    nodes: list[GesturalPhrase]
    edges: list[GraphEdge]
    params: GraphParams
    sources: list[dict]
    motions: dict[str, Motion] = field(repr=False)
    rest_index: int = 0
    energy_range: tuple[float, float] = (0.0, 1.0)
    stats: dict = field(default_factory=dict)
    _adj: dict | None = field(default=None, repr=False)

    @property
    def frame_time(self) -> float:
        return 1.0 / self.fps

    @property
    def rest(self) -> GesturalPhrase:
        return self.nodes[self.rest_index]

    def successors(self, i: int) -> list[GraphEdge]:
        """Edges leaving node ``i``."""
        if self._adj is None:
            adj: dict[int, list[GraphEdge]] = {}
            for e in self.edges:
                adj.setdefault(e.src, []).append(e)
            self._adj = adj
        return self._adj.get(i, [])

    def edge(self, i: int, j: int) -> GraphEdge | None:
        for e in self.successors(i):
            if e.dst == j:
                return e
        return None

    def node_index(self, name: str) -> int:
        for k, n in enumerate(self.nodes):
            if n.name == name:
                return k
        raise InputError(f"no node named {name!r} in the graph")


# ----------------------------------------------------------------------------- building


def _same_names(a: Skeleton, b: Skeleton) -> bool:
    return sorted(a.names) == sorted(b.names)


def conform_motion(motion: Motion, ref: Skeleton, fps: float, what: str) -> Motion:
    """``motion`` on skeleton ``ref`` at ``fps``: identical skeletons pass; same joint names are
    retargeted by name (bone offsets from ``ref``, root path scaled to ``ref``'s units; local
    rotations copied when the rest poses agree, else bone directions matched frame by frame,
    see :func:`_retarget_rotations`); anything else is an InputError."""
    sk = motion.skeleton
    if abs(motion.fps - fps) > 1e-3 * fps:
        motion = resample(motion, fps)
    same = sk.names == ref.names and np.allclose(sk.offsets, ref.offsets, atol=1e-9)
    if same:
        return Motion(ref, 1.0 / fps, motion.rotations, motion.translations)
    if not _same_names(sk, ref):
        missing = sorted(set(ref.names) - set(sk.names))
        extra = sorted(set(sk.names) - set(ref.names))
        raise InputError(
            f"{what} has a different skeleton than the first database "
            f"({sk.num_joints} vs {ref.num_joints} joints; missing {missing[:6]}, extra "
            f"{extra[:6]}): one graph needs one skeleton; build separate profiles or retarget "
            "the BVH first"
        )
    order = [sk.names.index(n) for n in ref.names]
    rot = motion.rotations[:, order]
    trans = np.broadcast_to(ref.offsets, (motion.num_frames, ref.num_joints, 3)).copy()
    trans[:, 0] = motion.translations[:, order[0]] * (sk.scale / ref.scale)
    src_dirs = _bone_directions(sk)[order]
    ref_dirs = _bone_directions(ref)
    both = np.isfinite(src_dirs[:, 0]) & np.isfinite(ref_dirs[:, 0])
    cos = np.sum(src_dirs[both] * ref_dirs[both], axis=1)
    if both.any() and np.degrees(np.arccos(np.clip(cos.min(), -1, 1))) > 5.0:
        rot = _retarget_rotations(sk, ref, motion, order, src_dirs, ref_dirs)
    return Motion(ref, 1.0 / fps, rot, trans)


def _bone_directions(sk: Skeleton) -> FloatArray:
    """``(J, 3)`` unit direction, in each joint's own frame, to its main child (the child with
    the longest offset); NaN for leaves."""
    out = np.full((sk.num_joints, 3), np.nan)
    for j in range(sk.num_joints):
        kids = np.flatnonzero(sk.parents == j)
        if kids.size == 0:
            continue
        lengths = np.linalg.norm(sk.offsets[kids], axis=1)
        c = int(kids[np.argmax(lengths)])
        if lengths.max() > 1e-9:
            out[j] = sk.offsets[c] / lengths.max()
    return out


def _retarget_rotations(
    sk: Skeleton,
    ref: Skeleton,
    motion: Motion,
    order: list[int],
    src_dirs: FloatArray,
    ref_dirs: FloatArray,
) -> FloatArray:
    """Same joint names, different rest poses (a T-pose CMU BVH onto the A-pose avatar): every
    bone of ``ref`` points where the source's bone points, frame by frame. World rotation
    ``W_t = W_s · A`` with ``A`` the shortest arc taking ``ref``'s rest bone direction onto the
    source's (in the joint's frame); locals follow from the parents' world rotations."""
    world = forward_kinematics(sk, motion.rotations, motion.translations)[..., :3, :3]
    ws = matrix_to_quat(world)[:, order]  # (F, J, 4) in ref's joint order
    a = quat_identity(ref.num_joints)
    ok = np.isfinite(src_dirs[:, 0]) & np.isfinite(ref_dirs[:, 0])
    u, v = ref_dirs[ok], src_dirs[ok]
    q = np.concatenate([np.cross(u, v), 1.0 + np.sum(u * v, axis=1, keepdims=True)], axis=1)
    flip = q[:, 3] < 1e-9  # opposite directions: any perpendicular axis
    q[flip] = np.c_[np.cross(u[flip], [0.0, 0.0, 1.0]), np.zeros(int(flip.sum()))]
    a[ok] = quat_normalize(q)
    wt = quat_multiply(ws, a[None])
    local = wt.copy()
    par = ref.parents[1:]
    local[:, 1:] = quat_multiply(quat_conjugate(wt[:, par]), wt[:, 1:])
    return quat_normalize(local)


def posture_distance(
    a: FloatArray, b: FloatArray, weights: FloatArray, chunk: int = 256
) -> FloatArray:
    """Lee et al.'s joint-angle distance between every pose of ``a`` ``(N, J, 4)`` and of ``b``
    ``(M, J, 4)``: ``Σ_k w_k (θ_k / 2)²`` with θ the geodesic angle (‖log(q⁻¹q')‖ = θ/2)."""
    a, b = quat_normalize(a), quat_normalize(b)
    out = np.empty((a.shape[0], b.shape[0]))
    keep = weights > 0
    a, b, w = a[:, keep], b[:, keep], weights[keep]
    for s in range(0, a.shape[0], chunk):
        dot = np.abs(np.einsum("ijc,kjc->ikj", a[s : s + chunk], b))
        half = np.arccos(np.clip(dot, 0.0, 1.0))  # θ/2
        out[s : s + chunk] = np.einsum("ikj,j->ik", half * half, w)
    return out


def _angular_speed(m: Motion) -> FloatArray:
    """``(F-1, J)`` joint angular speeds (rad/s)."""
    if m.num_frames < 2:
        return np.zeros((1, m.skeleton.num_joints))
    return quat_angle(m.rotations[:-1], m.rotations[1:]) * m.fps


def build_motion_graph(
    databases: Sequence[GestureDatabase],
    params: GraphParams = GraphParams(),
    progress: ProgressFn | None = None,
) -> MotionGraph:
    """Build the GMG of ``databases`` (§3.2.1); see the module docstring."""
    dbs = list(databases)
    if not dbs:
        raise InputError("a motion graph needs at least one gesture database")
    ref = dbs[0].motion.skeleton
    fps = float(dbs[0].motion.fps)
    weights = params.weights_for(ref)
    report(progress, 0.0, "collecting gestural phrases")
    motions: dict[str, Motion] = {}
    nodes: list[GesturalPhrase] = []
    originals: list[tuple[int, int]] = []
    sources = []
    used: set[str] = {REST}
    for d in dbs:
        name = d.name
        k = 2
        while name in used:
            name = f"{d.name}-{k}"
            k += 1
        used.add(name)
        m = conform_motion(d.motion, ref, fps, f"database {d.name!r}")
        ratio = d.motion.fps / fps
        motions[name] = m
        sources.append(
            {
                "name": name,
                "path": d.source_path,
                "frames": m.num_frames,
                "fps": fps,
                "phrases": len(d.phrases),
                "annotation": d.meta.get("annotation"),
            }
        )
        prev = None
        for gp in sorted(d.phrases, key=lambda g: g.start):
            phases = [_scale_phase(p, ratio, m.num_frames) for p in gp.phases]
            phases = [p for p in phases if p is not None]
            if not any(p.kind == "stroke" for p in phases):
                continue
            node = GesturalPhrase(
                f"{name}/{gp.name}",
                name,
                phases[0].start,
                phases[-1].end,
                phases,
                only_stroke=gp.only_stroke,
            )
            nodes.append(node)
            if prev is not None:
                originals.append((prev, len(nodes) - 1))
            prev = len(nodes) - 1
            if params.reuse_strokes and not gp.only_stroke and len(phases) > 1:
                st = node.stroke
                assert st is not None
                nodes.append(
                    GesturalPhrase(
                        f"{name}/{gp.name}/stroke",
                        name,
                        st.start,
                        st.end,
                        [Phase("stroke", st.start, st.end, st.apex)],
                        only_stroke=True,
                    )
                )
    if not nodes:
        raise InputError("the databases hold no gestural phrase with a stroke")
    gps_initial = len(nodes)
    rest_motion = conform_motion(dbs[0].rest, ref, fps, "the rest pose")
    if rest_motion.num_frames < 2:  # a still pose: the rest node holds it
        rest_frames = max(2, round(params.rest_seconds * fps))
        rest_motion = Motion(
            ref,
            1.0 / fps,
            np.repeat(rest_motion.rotations[:1], rest_frames, axis=0),
            np.repeat(rest_motion.translations[:1], rest_frames, axis=0),
        )
    rest_frames = rest_motion.num_frames  # an idle clip loops while the walk rests
    motions[REST] = rest_motion
    rest_index = len(nodes)
    nodes.append(GesturalPhrase(REST, REST, 0, rest_frames, [], is_rest=True))
    report(progress, 0.2, "stroke strengths")
    lo, hi = set_strengths([n for n in nodes if not n.is_rest], motions)
    report(progress, 0.35, "posture distances")
    starts = np.stack([motions[n.source].rotations[n.start] for n in nodes])
    ends = np.stack([motions[n.source].rotations[n.end - 1] for n in nodes])
    ends[rest_index] = starts[rest_index]  # the rest pose: its idle loop starts and ends there
    dist = posture_distance(ends, starts, weights)
    if params.velocity_weight > 0:
        vs = np.stack([_frame_velocity(motions[n.source], n.start) for n in nodes])
        ve = np.stack([_frame_velocity(motions[n.source], n.end - 1) for n in nodes])
        dv = ((ve[:, None] - vs[None]) ** 2 * weights).sum(-1)
        dist = dist + params.velocity_weight * dv
    n_nodes = len(nodes)
    s0 = float(params.threshold)
    adj = dist < s0
    np.fill_diagonal(adj, False)
    orig = np.zeros_like(adj)
    if originals:
        oi = np.array(originals)
        orig[oi[:, 0], oi[:, 1]] = True
    allowed = adj | orig
    edges_initial = int(allowed.sum())
    report(progress, 0.6, "strongly connected components")
    keep = _largest_scc(allowed, rest_index)
    if keep is None or int(keep.sum()) - 1 < 1:
        hint = suggest_threshold(dist, orig, rest_index)
        raise InputError(
            f"threshold s0 = {s0:g} leaves an empty graph: the rest pose and the gestures are "
            f"not mutually reachable; try --threshold {hint:.3g} (posture distances here range "
            f"{float(dist[~np.eye(n_nodes, dtype=bool)].min()):.3g}–{float(dist.max()):.3g})"
        )
    idx = np.flatnonzero(keep)
    remap = -np.ones(n_nodes, dtype=np.int64)
    remap[idx] = np.arange(idx.size)
    report(progress, 0.7, "blend lengths")
    # each joint's typical speed: its mean angular speed over the recordings
    speeds = np.concatenate([_angular_speed(m) for k, m in motions.items() if k != REST])
    mean_speed = np.maximum(np.mean(speeds, axis=0), 1e-3)
    src, dst = np.nonzero(allowed & keep[:, None] & keep[None, :])
    gap = quat_angle(ends[src], starts[dst])  # (E, J)
    wmask = weights > 0
    # the weighted angular gap covered at the weighted mean angular speed of the same joints
    blend_s = (gap[:, wmask] @ weights[wmask]) / float(mean_speed[wmask] @ weights[wmask])
    blend_s = np.clip(blend_s, params.min_blend, params.max_blend)
    blend = np.maximum(1, np.round(blend_s * fps)).astype(int)
    report(progress, 0.75, "safe transitions")
    v_max = hand_speed_bound(motions, ref) if params.pop_check else float("inf")
    blend, pad, safe = safe_transitions(nodes, motions, ref, src, dst, blend, v_max, params)
    unsafe = int((~safe).sum())
    if unsafe:  # edges with no pop-free blend in the frames they have: gone, then SCC again
        ok = np.zeros_like(allowed)
        ok[src[safe], dst[safe]] = True
        keep = _largest_scc(ok, rest_index)
        if keep is None or int(keep.sum()) - 1 < 1:
            raise InputError(
                f"no transition of this graph can be blended without a pop (hand speed above "
                f"{v_max:.3g} m/s, the 95th percentile of the recordings); try a lower "
                "--threshold or more similar databases"
            )
        sel = safe & keep[src] & keep[dst]
        src, dst, blend, pad = src[sel], dst[sel], blend[sel], pad[sel]
        idx = np.flatnonzero(keep)
        remap = -np.ones(n_nodes, dtype=np.int64)
        remap[idx] = np.arange(idx.size)
    edges = [
        GraphEdge(
            int(remap[a]),
            int(remap[b]),
            "original" if orig[a, b] else "transition",
            float(dist[a, b]),
            float(min(dist[a, b] / s0, 1.0)),
            int(L),
            int(P),
        )
        for a, b, L, P in zip(
            src.tolist(), dst.tolist(), blend.tolist(), pad.tolist(), strict=False
        )
    ]
    kept_nodes = [nodes[i] for i in idx]
    stats = {
        "nodes_initial": n_nodes,
        "gps_initial": gps_initial,
        "edges_initial": edges_initial,
        "original_edges_initial": int(orig.sum()),
        "edges_unsafe": unsafe,
        "hand_speed_bound": round(v_max, 6),
    }
    report(progress, 1.0, "done")
    return MotionGraph(
        ref,
        fps,
        kept_nodes,
        edges,
        params,
        sources,
        motions,
        int(remap[rest_index]),
        (lo, hi),
        stats,
    )


def _scale_phase(p: Phase, ratio: float, frames: int) -> Phase | None:
    if ratio == 1.0:
        return p
    s = round(p.start / ratio)
    e = min(frames, max(s + 1, round(p.end / ratio)))
    if e <= s:
        return None
    apex = None if p.apex is None else int(np.clip(round(p.apex / ratio), s, e - 1))
    return Phase(p.kind, s, e, apex)


#: The fastest a clip plays in synthesis (the paper's largest warp, §3.3.2): transitions are
#: checked at this speed as well as at the recorded one.
WARP_MARGIN = 1.2
#: The cases each blend is rendered in (speed, sub-frame phase, previous clip held): the
#: fastest, recorded and slowest speed, the next clip starting on or just before an output
#: frame, the previous clip playing through the window or held at its last pose.
#: Blends are checked against this fraction of the bound: the synthesis warps the two clips
#: independently (0.8–1.2) and starts them at any sub-frame time, which the cases above sample.
_MARGIN = 0.92
_CASES = (
    np.array([WARP_MARGIN, 1.0, 0.8, WARP_MARGIN, WARP_MARGIN, WARP_MARGIN]),
    np.array([0.999, 0.0, 0.0, 0.0, 0.999, 0.0]),
    np.array([False, False, False, False, True, True]),
)


def hand_speed_bound(motions: dict[str, Motion], skeleton: Skeleton, q: float = 95.0) -> float:
    """The ``q``-th percentile of the hands' world speed (m/s, the faster hand per frame) inside
    the recordings (the rest clip excluded): the speed no transition may exceed (no pops)."""
    hands = hand_joints(skeleton, AnnotateParams().hands)
    speeds = []
    for k, m in motions.items():
        if k == REST or m.num_frames < 2:
            continue
        p = world_positions(m)[:, hands]
        speeds.append(np.linalg.norm(np.diff(p, axis=0), axis=-1).max(axis=1) * m.fps)
    if not speeds:
        return float("inf")
    return float(np.percentile(np.concatenate(speeds), q))


def _node_lead(node: GesturalPhrase) -> int:
    """Frames from a GP's start to its stroke apex (only strokes: from the stroke start)."""
    s = node.stroke
    if s is None:
        return 0
    ap = (s.apex if s.apex is not None else s.end - 1) - s.start
    return ap if node.only_stroke else s.start - node.start + ap


def _chain(skeleton: Skeleton, joints: list[int]) -> list[int]:
    """``joints`` and all their ancestors, parents before children."""
    keep: set[int] = set()
    for j in joints:
        while j >= 0 and j not in keep:
            keep.add(j)
            j = int(skeleton.parents[j])
    return sorted(keep, key=lambda j: (int(skeleton.depths()[j]), j))


def blend_peak_speed(
    rot: FloatArray,
    root: FloatArray,
    a_lo: np.ndarray,
    a_hi: np.ndarray,
    b_lo: np.ndarray,
    b_hi: np.ndarray,
    length: np.ndarray,
    pad: np.ndarray,
    omega: float,
    skeleton: Skeleton,
    hands: list[int],
    fps: float,
    phase: float = 0.0,
    a_static: bool = False,
) -> FloatArray:
    """Peak hand speed (m/s) through the start–end blends of ``n`` transitions, rendered as
    :mod:`cgvr.gesture.synth` renders them: window frame ``u`` (of L = ``length``) shows
    slerp(prev at ``a_hi - (L - u)·ω``, next at ``b_lo + max(u - pad, 0)·ω``, smoothstep
    ``α((u+1)/(L+1))``), one frame before and after the window included; the next clip's root
    continues from the previous one's. ``rot`` ``(F, J, 4)``/``root`` ``(F, 3)`` are all
    recordings concatenated; ``a_*``/``b_*`` the clips' frame ranges in them. ``phase`` shifts
    the next clip's start by a fraction of a frame, ``a_static`` holds the previous clip at its
    last pose. Only the joints between the root and the hands are evaluated (forward kinematics
    of that chain). The NumPy reference of the Numba kernel :func:`safe_transitions` uses."""
    chain = _chain(skeleton, hands)
    rot = rot[:, chain]
    L = length.astype(np.float64)[:, None]
    u = np.arange(-1, int(length.max()) + 1, dtype=np.float64)[None]
    xa = np.clip(a_hi[:, None] - (L - u) * omega, a_lo[:, None], a_hi[:, None] - 1)
    if a_static:
        xa = np.broadcast_to(a_hi[:, None] - 1.0, xa.shape)
    xb = np.clip(
        b_lo[:, None] + np.maximum(u - pad[:, None] + phase, 0) * omega,
        b_lo[:, None],
        b_hi[:, None] - 1,
    )
    uu = np.clip((u + 1) / (L + 1), 0.0, 1.0)
    alpha = uu * uu * (3 - 2 * uu)

    def at(x: np.ndarray) -> tuple[FloatArray, FloatArray]:
        i0 = np.floor(x).astype(np.int64)
        i1 = np.minimum(i0 + 1, np.ceil(x).astype(np.int64))
        f = (x - i0)[..., None]
        return quat_slerp(rot[i0], rot[i1], f), (1 - f) * root[i0] + f * root[i1]

    qa, ra = at(xa)
    qb, rb = at(xb)
    rb[..., [0, 2]] += ra[:, 1:2, [0, 2]] - rb[:, 1:2, [0, 2]]  # from window frame u = 0 on
    q = quat_slerp(qa, qb, alpha[..., None])
    r = (1 - alpha[..., None]) * ra + alpha[..., None] * rb
    # forward kinematics of the chain: world = parent world @ T(offset) @ R(q)
    mats = quat_to_matrix(q)  # (n, U, C, 3, 3)
    where = {j: c for c, j in enumerate(chain)}
    wr = np.empty_like(mats)
    wt = np.empty((*q.shape[:-1], 3))
    for c, j in enumerate(chain):
        par = int(skeleton.parents[j])
        if par < 0:
            wr[:, :, c] = mats[:, :, c]
            wt[:, :, c] = r
            continue
        pc = where[par]
        wt[:, :, c] = wt[:, :, pc] + wr[:, :, pc] @ skeleton.offsets[j]
        wr[:, :, c] = wr[:, :, pc] @ mats[:, :, c]
    pos = wt[:, :, [where[h] for h in hands]]
    speed = np.linalg.norm(np.diff(pos, axis=1), axis=-1).max(axis=2) * fps  # (n, U-1)
    valid = np.arange(speed.shape[1])[None] <= length[:, None]
    return np.where(valid, speed, 0.0).max(axis=1)


def safe_transitions(
    nodes: Sequence[GesturalPhrase],
    motions: dict[str, Motion],
    skeleton: Skeleton,
    src: np.ndarray,
    dst: np.ndarray,
    blend: np.ndarray,
    v_max: float,
    params: GraphParams,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per edge, the shortest pop-free blend: ``(blend frames, pad frames, safe)``.

    Start–end blending (Wang & Bodenheimer 2008) over the optimal length L moves the hands at
    ``(1-α)·v_prev + α·v_next + α'·gap``; where the gap is large or the next clip's preparation
    is itself fast this can exceed the recordings' 95th-percentile hand speed ``v_max`` (a pop).
    So each edge is rendered (:func:`blend_peak_speed`, at the recorded speed and at the largest
    warp) and, while it pops, first lengthened (L in steps of 0.1 s, the next clip moving in at
    most half its lead to the apex, the rest of the window holding its first pose), then blended
    into the next clip's held first pose (pad = L: the next clip starts when the blend ends),
    up to twice ``max_blend``. Edges with no safe blend within that are reported unsafe (the
    caller drops them)."""
    fps = motions[next(iter(motions))].fps
    names = list(motions)
    offs = np.cumsum([0] + [motions[k].num_frames for k in names])
    off = dict(zip(names, offs[:-1].tolist(), strict=False))
    rot = np.concatenate([motions[k].rotations for k in names])
    root = np.concatenate([motions[k].translations[:, 0] for k in names])
    lo = np.array([off[x.source] + x.start for x in nodes], dtype=np.int64)
    hi = np.array([off[x.source] + x.end for x in nodes], dtype=np.int64)
    lead = np.array([_node_lead(x) for x in nodes], dtype=np.int64)
    hands = hand_joints(skeleton, AnnotateParams().hands)
    l_max = max(int(blend.max()) if blend.size else 1, round(2 * params.max_blend * fps))
    step = max(1, round(0.1 * fps))
    L = blend.astype(np.int64)
    if not np.isfinite(v_max) or L.size == 0:
        return L, np.maximum(0, L - lead[dst] // 2), np.ones(L.shape, dtype=bool)
    from cgvr.gesture._kernels import safe_blends

    chain = _chain(skeleton, hands)
    where = {j: c for c, j in enumerate(chain)}
    parents = np.array([where.get(int(skeleton.parents[j]), -1) for j in chain], dtype=np.int64)
    return safe_blends(
        np.ascontiguousarray(rot[:, chain]),
        np.ascontiguousarray(root),
        np.ascontiguousarray(skeleton.offsets[chain], dtype=np.float64),
        parents,
        np.array([where[h] for h in hands], dtype=np.int64),
        lo[src], hi[src], lo[dst], hi[dst], L, lead[dst] // 2,
        int(l_max), int(step), *_CASES, float(v_max) * _MARGIN, float(fps),
    )  # fmt: skip


def _frame_velocity(m: Motion, f: int) -> FloatArray:
    f0, f1 = max(0, f - 1), min(m.num_frames - 1, f + 1)
    if f1 == f0:
        return np.zeros(m.skeleton.num_joints)
    return quat_angle(m.rotations[f0], m.rotations[f1]) * m.fps / (f1 - f0)


def _largest_scc(allowed: np.ndarray, rest_index: int) -> np.ndarray | None:
    """Mask of the largest strongly connected component, which must hold the rest node."""
    from scipy.sparse import csr_matrix  # only when building a graph
    from scipy.sparse.csgraph import connected_components

    n, labels = connected_components(csr_matrix(allowed), directed=True, connection="strong")
    sizes = np.bincount(labels, minlength=n)
    best = int(np.argmax(sizes))
    rest_label = labels[rest_index]
    if sizes[rest_label] < 2:
        return None
    if best != rest_label and sizes[best] > sizes[rest_label]:
        best = rest_label  # the walk starts and ends at rest: keep the component holding it
    return labels == best


def suggest_threshold(dist: np.ndarray, orig: np.ndarray, rest_index: int) -> float:
    """The smallest s0 whose largest SCC (with the rest node) holds a quarter of the nodes."""
    n = dist.shape[0]
    cand = np.unique(np.quantile(dist[~np.eye(n, dtype=bool)], np.linspace(0.01, 1, 60)))
    target = max(2, n // 4)
    for s in cand:
        a = (dist < s) | orig
        np.fill_diagonal(a, False)
        keep = _largest_scc(a, rest_index)
        if keep is not None and keep.sum() >= target:
            return float(s) * 1.01
    return float(cand[-1]) * 1.01


def graph_report(graph: MotionGraph) -> dict:
    """What the paper's tool shows (Fig. 8): nodes, edges and GPs initial/final, branching."""
    n = len(graph.nodes)
    gps = sum(1 for x in graph.nodes if not x.is_rest)
    e = len(graph.edges)
    out_deg = np.bincount([x.src for x in graph.edges], minlength=n)
    return {
        "nodes": n,
        "nodes_initial": graph.stats.get("nodes_initial", n),
        "edges_initial": graph.stats.get("edges_initial", e),
        "edges_final": e,
        "gps_initial": graph.stats.get("gps_initial", gps),
        "gps_final": gps,
        "only_stroke_gps": sum(1 for x in graph.nodes if x.only_stroke),
        "original_edges": sum(1 for x in graph.edges if x.kind == "original"),
        "transition_edges": sum(1 for x in graph.edges if x.kind == "transition"),
        "edges_unsafe": int(graph.stats.get("edges_unsafe", 0)),  # dropped: no pop-free blend
        "branching_factor": round(e / n, 3) if n else 0.0,
        "min_out_degree": int(out_deg.min()) if n else 0,
        "rest_out_degree": int(out_deg[graph.rest_index]),
        "threshold": graph.params.threshold,
        "fps": graph.fps,
        "sources": [s["name"] for s in graph.sources],
        "mean_blend_s": round(float(np.mean([x.blend_frames for x in graph.edges])) / graph.fps, 3)
        if graph.edges
        else 0.0,
    }


def plot_graph(graph: MotionGraph, path: str | os.PathLike[str]) -> Path:
    """A PNG picture of the GMG: GPs on a circle grouped by source in recording order (colour =
    strength, squares = only-stroke GPs), the rest node in the centre, original edges dark,
    transition edges light."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    n = len(graph.nodes)
    order = sorted(
        (i for i in range(n) if i != graph.rest_index),
        key=lambda i: (graph.nodes[i].source, graph.nodes[i].start, graph.nodes[i].only_stroke),
    )
    pos = np.zeros((n, 2))
    ang = np.linspace(0, 2 * np.pi, len(order), endpoint=False) + np.pi / 2
    pos[order] = np.c_[np.cos(ang), np.sin(ang)]
    fig = Figure(figsize=(8, 8.6), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    kinds = {"transition": ("#9db4cc", 0.25, 0.5), "original": ("#1f3b57", 0.9, 1.2)}
    for kind, (color, alpha, lw) in kinds.items():
        segs = [(pos[e.src], pos[e.dst]) for e in graph.edges if e.kind == kind]
        if segs:
            ax.add_collection(
                LineCollection(
                    segs,
                    colors=color,
                    alpha=alpha,
                    linewidths=lw,
                    label=f"{kind} edges ({len(segs)})",
                )
            )
    strength = np.array([x.strength for x in graph.nodes])
    gp = np.array([i for i in order if not graph.nodes[i].only_stroke], dtype=int)
    st = np.array([i for i in order if graph.nodes[i].only_stroke], dtype=int)
    sc = None
    if gp.size:
        sc = ax.scatter(
            *pos[gp].T,
            c=strength[gp],
            cmap="viridis",
            vmin=0,
            vmax=1,
            s=36,
            edgecolors="k",
            linewidths=0.4,
            zorder=3,
            label="gestural phrase",
        )
    if st.size:
        sc = ax.scatter(
            *pos[st].T * 1.08,
            c=strength[st],
            cmap="viridis",
            vmin=0,
            vmax=1,
            s=22,
            marker="s",
            edgecolors="k",
            linewidths=0.3,
            zorder=3,
            label="only stroke",
        )
    ax.scatter([0], [0], s=260, c="#d1495b", edgecolors="k", zorder=4, label="rest")
    if sc is not None:
        fig.colorbar(sc, ax=ax, shrink=0.6, label="GP strength (FMDistance, normalized)")
    rep = graph_report(graph)
    ax.set_title(
        f"gesture motion graph — {rep['gps_final']} GPs, {rep['edges_final']} edges, "
        f"branching {rep['branching_factor']:.2f}, s0 = {rep['threshold']:g}",
        fontsize=10,
    )
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, -0.12), ncol=3, fontsize=8, frameon=False)
    ax.set_xlim(-1.2, 1.2)
    ax.set_ylim(-1.2, 1.2)
    ax.set_aspect("equal")
    ax.axis("off")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    path = Path(path)
    write_bytes_atomic(path, buf.getvalue())
    return path


# ----------------------------------------------------------------------------- profiles


def save_profile(graph: MotionGraph, path: str | os.PathLike[str]) -> Path:
    """Write the GMG as a versioned ``.gmg`` file (a NumPy .npz: JSON header + arrays)."""
    sk = graph.skeleton
    header = {
        "format": PROFILE_FORMAT,
        "version": PROFILE_VERSION,
        "fps": graph.fps,
        "params": graph.params.to_dict(),
        "sources": graph.sources,
        "rest_index": graph.rest_index,
        "energy_range": list(graph.energy_range),
        "stats": graph.stats,
        "skeleton": {"names": sk.names, "scale": sk.scale},
        "nodes": [n.to_dict() for n in graph.nodes],
        "edges": [e.to_dict() for e in graph.edges],
        "motions": list(graph.motions),
    }
    arrays: dict[str, np.ndarray] = {
        "header": np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
        "parents": sk.parents,
        "offsets": sk.offsets,
    }
    if sk.rest_rotations is not None:
        arrays["rest_rotations"] = sk.rest_rotations
    for k, (_name, m) in enumerate(graph.motions.items()):
        arrays[f"rot{k}"] = m.rotations.astype(np.float32)
        arrays[f"root{k}"] = m.translations[:, 0].astype(np.float32)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    path = Path(path)
    write_bytes_atomic(path, buf.getvalue())
    return path


def load_profile(path: str | os.PathLike[str]) -> MotionGraph:
    """Read a ``.gmg`` profile written by :func:`save_profile` (InputError on bad/old files)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"profile {p} does not exist (make one with `cgvr gesture graph`)")
    data = read_bytes_limited(p, 512 * 1024 * 1024)
    try:
        z = np.load(io.BytesIO(data), allow_pickle=False)
        header = json.loads(bytes(z["header"]).decode())
    except Exception:
        raise FileFormatError(
            "not a gesture motion graph profile (.gmg written by `cgvr gesture graph`)", path=p
        ) from None
    if header.get("format") != PROFILE_FORMAT:
        raise FileFormatError("not a gesture motion graph profile", path=p)
    if header.get("version") not in (1, PROFILE_VERSION):
        raise FileFormatError(
            f"profile version {header.get('version')} is not supported (this cgvr reads "
            f"version {PROFILE_VERSION}); rebuild it with `cgvr gesture graph`",
            path=p,
        )
    try:
        sk_h = header["skeleton"]
        sk = Skeleton(
            sk_h["names"],
            z["parents"],
            z["offsets"],
            z.get("rest_rotations", None),
            scale=sk_h["scale"],
        )
        fps = float(header["fps"])
        motions = {}
        for k, name in enumerate(header["motions"]):
            rot = z[f"rot{k}"].astype(np.float64)
            rot /= np.linalg.norm(rot, axis=-1, keepdims=True)
            trans = np.broadcast_to(sk.offsets, (rot.shape[0], sk.num_joints, 3)).copy()
            trans[:, 0] = z[f"root{k}"]
            motions[name] = Motion(sk, 1.0 / fps, rot, trans)
        nodes = []
        for d in header["nodes"]:
            phases = [
                Phase(ph["kind"], ph["start"], ph["end"], ph.get("apex")) for ph in d["phases"]
            ]
            nodes.append(
                GesturalPhrase(
                    d["name"],
                    d["source"],
                    d["start"],
                    d["end"],
                    phases,
                    d["only_stroke"],
                    d["strength"],
                    d["energy"],
                    d["is_rest"],
                )
            )
        edges = [GraphEdge(**e) for e in header["edges"]]
        params = GraphParams.from_dict(header["params"])
        for n in nodes:
            if n.source not in motions or n.end > motions[n.source].num_frames:
                raise ValueError(f"node {n.name} points outside its motion")
        for e in edges:
            if not (0 <= e.src < len(nodes) and 0 <= e.dst < len(nodes)):
                raise ValueError("edge out of range")
    except InputError:
        raise
    except (KeyError, TypeError, IndexError, AttributeError, *ZIP_ERRORS) as exc:
        raise FileFormatError(f"damaged profile: {exc}; rebuild it", path=p) from None
    graph = MotionGraph(
        sk,
        fps,
        nodes,
        edges,
        params,
        header["sources"],
        motions,
        int(header["rest_index"]),
        tuple(header["energy_range"]),
        header.get("stats", {}),
    )
    if header.get("version") == 1:
        _migrate_v1(graph)
    return graph


def _migrate_v1(graph: MotionGraph) -> None:
    """A version-1 profile's blends were not checked for pops: give each edge its pop-free
    blend (:func:`safe_transitions`); edges with none keep their blend, fully padded (counted
    in ``stats['edges_unsafe_kept']``: rebuild the profile to drop them)."""
    if not graph.edges:
        return
    src = np.array([e.src for e in graph.edges], dtype=np.int64)
    dst = np.array([e.dst for e in graph.edges], dtype=np.int64)
    blend = np.array([e.blend_frames for e in graph.edges], dtype=np.int64)
    v_max = hand_speed_bound(graph.motions, graph.skeleton)
    L, P, safe = safe_transitions(
        graph.nodes, graph.motions, graph.skeleton, src, dst, blend, v_max, graph.params
    )
    for e, ln, pd, ok in zip(graph.edges, L.tolist(), P.tolist(), safe.tolist(), strict=True):
        e.blend_frames, e.pad_frames = (ln, pd) if ok else (e.blend_frames, e.blend_frames)
    graph.stats = {
        **graph.stats,
        "migrated_from": 1,
        "edges_unsafe_kept": int((~safe).sum()),
        "hand_speed_bound": round(v_max, 6),
    }


def cache_dir() -> Path:
    """Where cgvr.gesture keeps what it builds once: ``$CGVR_CACHE_DIR/gesture``, else
    ``$XDG_CACHE_HOME/cgvr/gesture`` (``~/.cache/cgvr/gesture``); never inside the package."""
    root = os.environ.get("CGVR_CACHE_DIR")
    if root:
        return Path(root) / "gesture"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "cgvr" / "gesture"


def _default_key() -> str:
    """Changes whenever anything the default graph is made of changes: the generator's, the
    annotation's and the graph's code, the default parameters, the profile format, the
    avatar's skeleton file."""
    import hashlib

    h = hashlib.sha256()
    here = Path(__file__).parent
    for mod in ("generate", "graph", "annotate", "types", "_kernels"):
        h.update((here / f"{mod}.py").read_bytes())
    h.update(json.dumps(GraphParams().to_dict(), sort_keys=True).encode())
    h.update(str(PROFILE_VERSION).encode())
    try:
        from cgvr.face.avatar import avatar_path

        h.update(avatar_path().read_bytes())
    except (ImportError, OSError):
        pass
    return h.hexdigest()[:20]


@lru_cache(maxsize=1)
def _default_graph() -> MotionGraph:
    """Built once per machine and kept as a profile in :func:`cache_dir` (keyed by
    :func:`_default_key`); a missing, stale, damaged or unwritable cache just means building."""
    path = cache_dir() / f"default-{_default_key()}.gmg"
    if path.is_file():
        try:
            return load_profile(path)
        except (InputError, OSError, ValueError):
            pass
    from cgvr.gesture.generate import default_databases

    graph = build_motion_graph(default_databases(), GraphParams())
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        save_profile(graph, path)
        for old in path.parent.glob("default-*.gmg"):  # graphs of earlier versions
            if old != path:
                old.unlink(missing_ok=True)
    except OSError:
        pass
    return graph


def default_graph() -> MotionGraph:
    """The GMG of :func:`~cgvr.gesture.generate.default_databases` with :class:`GraphParams`
    defaults (built once, cached; a shallow copy, so callers may not mutate nodes)."""
    return replace(_default_graph())


__all__ = [
    "GraphEdge",
    "GraphParams",
    "MotionGraph",
    "build_motion_graph",
    "cache_dir",
    "conform_motion",
    "default_graph",
    "default_joint_weights",
    "graph_report",
    "load_profile",
    "plot_graph",
    "posture_distance",
    "save_profile",
    "suggest_threshold",
]
