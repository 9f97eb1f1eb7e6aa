"""The gesture motion graph: edges and weights against a brute-force build, strongly connected,
reports, profiles, and bad input."""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cgvr.core.errors import InputError
from cgvr.core.exchange.bvh import read_bvh
from cgvr.core.skeleton import Motion, Skeleton
from cgvr.gesture import (
    GraphParams,
    build_motion_graph,
    default_databases,
    default_graph,
    generate_database,
    graph_report,
    load_profile,
    make_database,
    plot_graph,
    save_profile,
    synthesize_from_accents,
)
from cgvr.gesture.graph import default_joint_weights


@pytest.fixture(scope="module")
def small_db():  # type: ignore[no-untyped-def]
    return generate_database("aggressive", 14.0, seed=11)


def _reach(adj: dict[int, set[int]], s: int) -> set[int]:
    seen, q = {s}, deque([s])
    while q:
        for v in adj.get(q.popleft(), ()):
            if v not in seen:
                seen.add(v)
                q.append(v)
    return seen


def test_edges_and_weights_match_a_brute_force_build(small_db) -> None:  # type: ignore[no-untyped-def]
    params = GraphParams(threshold=0.12)
    g = build_motion_graph([small_db], params)
    sk = small_db.motion.skeleton
    w = default_joint_weights(sk)
    weights = np.array([w[n] for n in sk.names])
    # nodes: every GP, every stroke again, and rest
    names = [f"aggressive/{gp.name}" for gp in small_db.phrases]
    names += [n + "/stroke" for n in names]
    names.append("rest")
    rot = small_db.motion.rotations

    def pose(name: str, at_end: bool) -> np.ndarray:
        if name == "rest":
            return small_db.rest.rotations[0]
        base = name.removeprefix("aggressive/")
        stroke = base.endswith("/stroke")
        gp = next(p for p in small_db.phrases if p.name == base.removesuffix("/stroke"))
        a, b = (gp.stroke.start, gp.stroke.end) if stroke else (gp.start, gp.end)
        return rot[b - 1] if at_end else rot[a]

    allowed: dict[int, set[int]] = {}
    dist = {}
    for i, a in enumerate(names):
        ea = Rotation.from_quat(pose(a, True))
        for j, b in enumerate(names):
            if i == j:
                continue
            sb = Rotation.from_quat(pose(b, False))
            theta = (ea.inv() * sb).magnitude()
            d = float(np.sum(weights * (theta / 2) ** 2))
            dist[a, b] = d
            consecutive = (
                j == i + 1 and i < len(small_db.phrases) - 1
            )  # original edges: next GP in the recording
            if d < params.threshold or consecutive:
                allowed.setdefault(i, set()).add(j)
    rest = len(names) - 1
    scc = {v for v in _reach(allowed, rest) if rest in _reach(allowed, v)}
    kept = sorted(names[v] for v in scc)
    assert sorted(n.name for n in g.nodes) == kept
    brute_edges = {(names[i], names[j]) for i in scc for j in allowed.get(i, ()) if j in scc}
    ours = {(g.nodes[e.src].name, g.nodes[e.dst].name) for e in g.edges}
    # edges with no pop-free blend are dropped (then the SCC again): only those may be missing
    assert ours <= brute_edges
    if g.stats["edges_unsafe"] == 0:
        assert ours == brute_edges
    for e in g.edges:
        a, b = g.nodes[e.src].name, g.nodes[e.dst].name
        assert e.distance == pytest.approx(dist[a, b], abs=1e-9)
        assert e.weight == pytest.approx(min(dist[a, b] / params.threshold, 1.0), abs=1e-9)
        assert 0.0 <= e.weight <= 1.0
        assert round(params.min_blend * 30) <= e.blend_frames <= round(2 * params.max_blend * 30)
        assert 0 <= e.pad_frames <= e.blend_frames
    assert g.stats["edges_initial"] == sum(len(v) for v in allowed.values())


def test_the_graph_is_strongly_connected_without_dead_ends() -> None:
    g = default_graph()
    adj: dict[int, set[int]] = {}
    for e in g.edges:
        adj.setdefault(e.src, set()).add(e.dst)
    n = len(g.nodes)
    assert all(adj.get(i) for i in range(n)), "a node without successors (dead end)"
    assert _reach(adj, g.rest_index) == set(range(n))
    radj: dict[int, set[int]] = {}
    for e in g.edges:
        radj.setdefault(e.dst, set()).add(e.src)
    assert _reach(radj, g.rest_index) == set(range(n))


def test_report_counts() -> None:
    g = default_graph()
    r = graph_report(g)
    assert r["nodes"] == len(g.nodes) and r["edges_final"] == len(g.edges)
    assert r["gps_final"] == len(g.nodes) - 1
    assert r["branching_factor"] == pytest.approx(len(g.edges) / len(g.nodes), abs=1e-3)
    assert r["gps_initial"] >= r["gps_final"] and r["edges_initial"] >= r["edges_final"]
    assert r["only_stroke_gps"] > 0 and r["original_edges"] > 0
    assert r["threshold"] == GraphParams().threshold
    strengths = [x.strength for x in g.nodes if not x.is_rest]
    assert min(strengths) == 0.0 and max(strengths) == 1.0
    # every stroke of the database is also an only-stroke GP (§3.2.1 reuse)
    only = [x for x in g.nodes if x.only_stroke]
    assert all(len(x.phases) == 1 and x.phases[0].kind == "stroke" for x in only)


def test_empty_graph_threshold_says_so_and_suggests_a_value(small_db) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match=r"empty graph.*try --threshold") as exc:
        build_motion_graph([small_db], GraphParams(threshold=1e-6))
    hint = float(str(exc.value).split("--threshold ")[1].split()[0])
    g = build_motion_graph([small_db], GraphParams(threshold=hint))
    assert len(g.nodes) >= 3


def test_profile_round_trip(tmp_path: Path, small_db) -> None:  # type: ignore[no-untyped-def]
    g = build_motion_graph([small_db], GraphParams(threshold=0.2))
    p = save_profile(g, tmp_path / "x.gmg")
    h = load_profile(p)
    assert graph_report(h) == graph_report(g)
    assert [n.to_dict() for n in h.nodes] == [n.to_dict() for n in g.nodes]
    assert [e.to_dict() for e in h.edges] == [e.to_dict() for e in g.edges]
    assert h.params == g.params and h.sources == g.sources
    acc = [(1.0, 0.5), (2.5, 0.9), (4.0, 0.2)]
    a = synthesize_from_accents(g, acc, 6.0)
    b = synthesize_from_accents(h, acc, 6.0)
    assert [x.gp for x in a.timeline] == [x.gp for x in b.timeline]
    np.testing.assert_allclose(a.motion.rotations, b.motion.rotations, atol=1e-6)


def test_bad_profiles(tmp_path: Path, small_db) -> None:  # type: ignore[no-untyped-def]
    junk = tmp_path / "junk.gmg"
    junk.write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(InputError, match="not a gesture motion graph"):
        load_profile(junk)
    with pytest.raises(InputError, match="does not exist"):
        load_profile(tmp_path / "missing.gmg")
    import io
    import json

    g = build_motion_graph([small_db], GraphParams(threshold=0.2))
    p = save_profile(g, tmp_path / "old.gmg")
    z = dict(np.load(p))
    header = json.loads(bytes(z["header"]).decode())
    header["version"] = 0
    z["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **z)
    p.write_bytes(buf.getvalue())
    with pytest.raises(InputError, match="version 0 is not supported"):
        load_profile(p)


def test_mixed_skeletons(shared_data: Path, small_db) -> None:  # type: ignore[no-untyped-def]
    # the CMU skeleton has the avatar's joint names in another order: retargeted by name
    cmu = read_bvh(shared_data / "mocap" / "cmu_18_08_explain_hand_gestures_excerpt_30fps.bvh")
    cmu_db = make_database("cmu", cmu)
    # (the pop check would drop every transition between the two styles of motion)
    g = build_motion_graph([small_db, cmu_db], GraphParams(threshold=10.0, pop_check=False))
    assert g.skeleton.names == small_db.motion.skeleton.names
    assert any(n.source == "cmu" for n in g.nodes)
    # a skeleton with other names cannot join
    sk = Skeleton(
        ["root", "arm", "LeftHand", "RightHand"],
        [-1, 0, 1, 1],
        [[0, 1, 0], [0, 0.3, 0], [0.3, 0, 0], [-0.3, 0, 0]],
    )
    rot = np.tile([0.0, 0.0, 0.0, 1.0], (60, 4, 1))
    t = np.linspace(0, 2 * np.pi, 60)
    ang = 0.8 * np.sin(t) ** 2
    rot[:, 1] = np.c_[np.zeros(60), np.zeros(60), np.sin(ang / 2), np.cos(ang / 2)]
    toy = Motion(sk, 1 / 30, rot, np.tile(sk.offsets, (60, 1, 1)))
    from cgvr.gesture import GesturalPhrase, GestureDatabase, Phase

    toy_db = GestureDatabase(
        "toy",
        toy,
        [
            GesturalPhrase(
                "g",
                "toy",
                5,
                50,
                [
                    Phase("preparation", 5, 15),
                    Phase("stroke", 15, 25, 24),
                    Phase("retraction", 25, 50),
                ],
            )
        ],
        Motion.rest(sk),
    )
    with pytest.raises(InputError, match="different skeleton"):
        build_motion_graph([small_db, toy_db])


def test_joint_weights(small_db) -> None:  # type: ignore[no-untyped-def]
    w = default_joint_weights(small_db.motion.skeleton)
    assert w["Hips"] == 0 and w["LeftUpLeg"] == 0 and w["RightFoot"] == 0
    assert w["LeftArm"] == 1 and w["Head"] == 1 and w["Spine"] == 1
    with pytest.raises(InputError, match="lacks"):
        build_motion_graph([small_db], GraphParams(joint_weights={"Tail": 1.0}))
    with pytest.raises(InputError, match="every joint weight is 0"):
        build_motion_graph([small_db], GraphParams(joint_weights=dict.fromkeys(w, 0.0)))
    # legs on: a leg-only difference now counts
    heavy = build_motion_graph(
        [small_db], GraphParams(threshold=0.12, joint_weights={"Head": 50.0})
    )
    base = build_motion_graph([small_db], GraphParams(threshold=0.12))
    assert len(heavy.edges) < len(base.edges)


def test_plot_graph(tmp_path: Path) -> None:
    from PIL import Image

    out = plot_graph(default_graph(), tmp_path / "g.png")
    im = Image.open(out)
    assert im.format == "PNG" and im.size[0] > 500
    assert len(default_databases()) == 2


def test_retarget_by_name_matches_bone_directions(shared_data: Path) -> None:
    """A T-pose CMU BVH onto the A-pose avatar: every bone points where the source's points."""
    from cgvr.core.skeleton import world_positions
    from cgvr.face.avatar import load_avatar
    from cgvr.gesture.graph import conform_motion

    src = read_bvh(shared_data / "mocap" / "cmu_18_08_explain_hand_gestures_excerpt_30fps.bvh")
    av = load_avatar().skeleton
    out = conform_motion(src, av, 30.0, "cmu")
    assert out.skeleton is av and out.num_frames == src.num_frames
    ps, pt = world_positions(src), world_positions(out)
    checked = 0
    for j, name in enumerate(av.names):
        p = int(av.parents[j])
        if p < 0 or np.linalg.norm(av.offsets[j]) < 1e-6:
            continue
        siblings = np.flatnonzero(av.parents == p)
        if np.argmax(np.linalg.norm(av.offsets[siblings], axis=1)) != list(siblings).index(j):
            continue  # only the parent's main child is matched
        js, ps_ = src.skeleton.index(name), int(src.skeleton.parents[src.skeleton.index(name)])
        if np.linalg.norm(src.skeleton.offsets[js]) < 1e-6:
            continue  # a zero-length bone in the source has no direction to match
        a = ps[:, js] - ps[:, ps_]
        b = pt[:, j] - pt[:, p]
        cos = np.sum(a * b, axis=1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.01, name
        checked += 1
    assert checked >= 15


def test_blends_pass_the_pop_check_of_an_independent_numpy_render() -> None:
    """Every kept edge's (blend, pad), rendered by the NumPy reference (slerp everywhere, FK of
    the arm chains), keeps the hands under the recordings' 95th-percentile speed in each case
    the Numba kernel checked; and the kernel is not vacuous: the optimal blend lengths alone
    (no pad) pop on some edges."""
    from cgvr.gesture.graph import _CASES, _MARGIN, _node_lead, blend_peak_speed, hand_joints

    g = default_graph()
    names = list(g.motions)
    offs = np.cumsum([0] + [g.motions[k].num_frames for k in names])
    off = dict(zip(names, offs[:-1].tolist(), strict=False))
    rot = np.concatenate([g.motions[k].rotations for k in names])
    root = np.concatenate([g.motions[k].translations[:, 0] for k in names])
    rng = np.random.default_rng(0)
    edges = [g.edges[i] for i in rng.choice(len(g.edges), 400, replace=False)]
    lo = np.array([off[g.nodes[e.src].source] + g.nodes[e.src].start for e in edges])
    hi = np.array([off[g.nodes[e.src].source] + g.nodes[e.src].end for e in edges])
    blo = np.array([off[g.nodes[e.dst].source] + g.nodes[e.dst].start for e in edges])
    bhi = np.array([off[g.nodes[e.dst].source] + g.nodes[e.dst].end for e in edges])
    L = np.array([e.blend_frames for e in edges])
    P = np.array([e.pad_frames for e in edges])
    hands = hand_joints(g.skeleton, ("LeftHand", "RightHand"))
    bound = g.stats["hand_speed_bound"] * _MARGIN
    for omega, phase, static in zip(*_CASES, strict=True):
        pk = blend_peak_speed(
            rot, root, lo, hi, blo, bhi, L, P, float(omega), g.skeleton, hands, 30.0,
            float(phase), bool(static),
        )  # fmt: skip
        assert pk.max() <= bound * (1 + 1e-4), (omega, phase, static, pk.max(), bound)
    lead = np.array([_node_lead(g.nodes[e.dst]) for e in edges])
    short = blend_peak_speed(
        rot, root, lo, hi, blo, bhi, np.full(len(edges), 3), np.maximum(0, 3 - lead // 2),
        1.0, g.skeleton, hands, 30.0,
    )  # fmt: skip
    assert (short > bound).any()


def test_a_version_1_profile_is_migrated_to_pop_free_blends(tmp_path: Path, small_db) -> None:  # type: ignore[no-untyped-def]
    """Version 1 wrote edges without pad frames and with unchecked blends: loading one gives
    every edge the blend a fresh build gives it."""
    import io
    import json

    g = build_motion_graph([small_db], GraphParams(threshold=0.2))
    p = save_profile(g, tmp_path / "v1.gmg")
    z = dict(np.load(p))
    header = json.loads(bytes(z["header"]).decode())
    header["version"] = 1
    for e in header["edges"]:
        e.pop("pad_frames")
        e["blend_frames"] = 3
    z["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **z)
    p.write_bytes(buf.getvalue())
    h = load_profile(p)
    assert h.stats["migrated_from"] == 1 and h.stats["edges_unsafe_kept"] >= 0
    assert any(e.blend_frames > 3 for e in h.edges) and any(e.pad_frames > 0 for e in h.edges)
    # the migrated blends pass the NumPy reference render (edges with none are fully padded)
    from cgvr.gesture.graph import _MARGIN, blend_peak_speed, hand_joints

    m = h.motions["aggressive"]
    edges = [e for e in h.edges if h.rest_index not in (e.src, e.dst)]
    ok = [e for e in edges if e.pad_frames < e.blend_frames or e.blend_frames <= 30]
    lo = np.array([h.nodes[e.src].start for e in ok])
    hi = np.array([h.nodes[e.src].end for e in ok])
    blo = np.array([h.nodes[e.dst].start for e in ok])
    bhi = np.array([h.nodes[e.dst].end for e in ok])
    pk = blend_peak_speed(
        m.rotations, m.translations[:, 0], lo, hi, blo, bhi,
        np.array([e.blend_frames for e in ok]), np.array([e.pad_frames for e in ok]), 1.0,
        h.skeleton, hand_joints(h.skeleton, ("LeftHand", "RightHand")), h.fps,
    )  # fmt: skip
    unsafe = h.stats["edges_unsafe_kept"]
    assert int((pk > h.stats["hand_speed_bound"] * _MARGIN * (1 + 1e-4)).sum()) <= unsafe


def test_the_default_graph_is_built_once_and_kept_in_the_user_cache(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from cgvr.gesture import generate
    from cgvr.gesture import graph as graph_mod

    small = [generate_database("neutral", 12.0, seed=3)]  # stands in for the 2 x 65 s library
    monkeypatch.setattr(generate, "default_databases", lambda: small)
    monkeypatch.setenv("CGVR_CACHE_DIR", str(tmp_path))
    graph_mod._default_graph.cache_clear()
    try:
        first = graph_mod.default_graph()
        files = list((tmp_path / "gesture").glob("default-*.gmg"))
        assert len(files) == 1
        graph_mod._default_graph.cache_clear()

        def no_build(*a, **k):  # type: ignore[no-untyped-def]
            raise AssertionError("rebuilt although the cache holds the graph")

        monkeypatch.setattr(graph_mod, "build_motion_graph", no_build)
        again = graph_mod.default_graph()
        assert [n.name for n in again.nodes] == [n.name for n in first.nodes]
        assert [(e.src, e.dst, e.blend_frames, e.pad_frames) for e in again.edges] == [
            (e.src, e.dst, e.blend_frames, e.pad_frames) for e in first.edges
        ]
        files[0].write_bytes(b"damaged")  # a damaged cache entry is rebuilt, not an error
        graph_mod._default_graph.cache_clear()
        monkeypatch.setattr(graph_mod, "build_motion_graph", build_motion_graph)
        assert len(graph_mod.default_graph().edges) == len(first.edges)
    finally:
        graph_mod._default_graph.cache_clear()
