"""Gesture database: automatic annotation against the generator's exact phases, the annotation
file, real CMU clips, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cgvr.core.errors import InputError
from cgvr.core.exchange.bvh import read_bvh
from cgvr.core.skeleton import Motion
from cgvr.gesture import (
    PHASES,
    AnnotateParams,
    annotate_motion,
    default_databases,
    load_database,
    make_database,
    read_annotation,
    write_annotation,
)
from cgvr.gesture.export import write_gesture_bvh
from cgvr.gesture.plot import plot_annotation


def _boundaries(phrases) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.array(sorted({x for gp in phrases for ph in gp.phases for x in (ph.start, ph.end)}))


@pytest.mark.parametrize("style", ["neutral", "aggressive"])
def test_automatic_annotation_matches_the_generators_ground_truth(style: str) -> None:
    db = {d.name: d for d in default_databases()}[style]
    found = annotate_motion(db.motion)
    truth = db.phrases
    assert len(truth) > 30
    # phase boundaries: every true boundary has a detected one nearby (median <= 2 frames)
    det = _boundaries(found)
    err = np.array([np.abs(det - b).min() for b in _boundaries(truth)])
    assert np.median(err) <= 2, np.percentile(err, [50, 90])
    # and the detection does not invent many boundaries either
    back = np.array([np.abs(_boundaries(truth) - b).min() for b in det])
    assert np.median(back) <= 2
    # >= 90 % of the strokes found: a detected stroke holds the true apex
    strokes = [ph for gp in found for ph in gp.phases if ph.kind == "stroke"]
    hit = sum(any(s.start <= gp.apex <= s.end for s in strokes) for gp in truth)
    assert hit / len(truth) >= 0.9, hit / len(truth)
    # and the detected apexes are near the true ones (maximum extension of the stroke)
    apex_err = []
    for gp in truth:
        near = [s.apex for s in strokes if s.start <= gp.apex <= s.end]
        if near:
            apex_err.append(abs(near[0] - gp.apex))
    assert np.median(apex_err) <= 2


def test_phases_are_ordered_and_named() -> None:
    db = default_databases()[0]
    for gp in annotate_motion(db.motion):
        kinds = [p.kind for p in gp.phases]
        assert set(kinds) <= set(PHASES) and kinds.count("stroke") == 1
        assert [PHASES.index(k) for k in kinds] == sorted(PHASES.index(k) for k in kinds)
        assert gp.phases[0].start == gp.start and gp.phases[-1].end == gp.end
        for a, b in zip(gp.phases, gp.phases[1:], strict=False):
            assert a.end == b.start
        st = gp.stroke
        assert st is not None and st.start <= st.apex < st.end


def test_strengths_are_normalized_kinetic_energy() -> None:
    db = default_databases()[1]
    s = np.array([gp.strength for gp in db.phrases])
    e = np.array([gp.energy for gp in db.phrases])
    assert s.min() == 0.0 and s.max() == 1.0
    le = np.log(e)  # min-max on a log scale
    np.testing.assert_allclose(s, (le - le.min()) / (le.max() - le.min()))
    # brute force: the mass-weighted mean squared joint speed (relative to the root) of a stroke
    from cgvr.core.skeleton import world_positions
    from cgvr.gesture.annotate import segment_masses

    gp = db.phrases[3]
    st = gp.stroke
    p = world_positions(db.motion)[st.start - 1 : st.end + 1]
    rel = p - p[:, :1]
    v = np.diff(rel, axis=0) * db.motion.fps
    masses = segment_masses(db.motion.skeleton)
    brute = sum(masses[j] * np.mean(np.sum(v[:, j] ** 2, axis=1)) for j in range(len(masses)))
    assert gp.energy == pytest.approx(brute, rel=1e-9)


def test_annotation_file_round_trip_and_is_found_beside_the_bvh(tmp_path: Path) -> None:
    db = default_databases()[0]
    bvh = tmp_path / "talk.bvh"
    write_gesture_bvh(bvh, db.motion)
    write_annotation(tmp_path / "talk.gestures.json", db.phrases, db.motion.num_frames, 30.0)
    doc = json.loads((tmp_path / "talk.gestures.json").read_text())
    assert doc["format"] == "cgvr-gestures" and doc["version"] == 1
    assert {p["kind"] for ph in doc["phrases"] for p in ph["phases"]} <= set(PHASES)
    loaded = load_database(bvh)
    assert loaded.meta["annotation"].endswith("talk.gestures.json")
    assert [(g.start, g.end) for g in loaded.phrases] == [(g.start, g.end) for g in db.phrases]
    assert [[p.to_dict() for p in g.phases] for g in loaded.phrases] == [
        [p.to_dict() for p in g.phases] for g in db.phrases
    ]
    phrases, header = read_annotation(tmp_path / "talk.gestures.json", db.motion.num_frames)
    assert header["frames"] == db.motion.num_frames and len(phrases) == len(db.phrases)


def test_without_annotation_the_bvh_is_annotated_automatically(tmp_path: Path) -> None:
    db = default_databases()[0]
    bvh = tmp_path / "mine.bvh"
    write_gesture_bvh(bvh, db.motion)
    loaded = load_database(bvh)
    assert loaded.meta["annotation"] == "automatic"
    assert len(loaded.phrases) >= 0.9 * len(db.phrases)
    assert loaded.rest.num_frames == 1


def test_real_cmu_clips_are_annotated_and_plotted(shared_data: Path, tmp_path: Path) -> None:
    from PIL import Image

    clip = shared_data / "mocap" / "cmu_18_08_explain_hand_gestures_excerpt_30fps.bvh"
    motion = read_bvh(clip)
    phrases = annotate_motion(motion)
    # 2.67 s of conversational beats, speed peaks ~1 s apart: at least one phrase with a stroke
    assert len(phrases) >= 1
    for gp in phrases:
        assert gp.stroke is not None and 0 <= gp.start < gp.end <= motion.num_frames
    out = plot_annotation(motion, phrases, tmp_path / "cmu.png", title=clip.name)
    assert Image.open(out).size[0] > 600
    wave = read_bvh(shared_data / "mocap" / "141_16.bvh")  # 120 fps wave: thresholds in m/s
    assert len(annotate_motion(wave)) >= 1


def test_a_database_without_gestures_is_a_clear_error(tmp_path: Path) -> None:
    still = Motion.rest(default_databases()[0].motion.skeleton, 90)
    with pytest.raises(InputError, match="no gestures detected"):
        make_database("still", still)
    assert annotate_motion(still) == []


def _doc(frames: int = 100, **phrase) -> dict:  # type: ignore[no-untyped-def]
    ph = {
        "start": 10,
        "end": 40,
        "phases": [
            {"kind": "preparation", "start": 10, "end": 20},
            {"kind": "stroke", "start": 20, "end": 28, "apex": 27},
            {"kind": "retraction", "start": 28, "end": 40},
        ],
    } | phrase
    return {"format": "cgvr-gestures", "version": 1, "frames": frames, "fps": 30, "phrases": [ph]}


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        (_doc(frames=120), "120 frames but the BVH has 100"),
        (_doc(end=140, phases=[{"kind": "stroke", "start": 100, "end": 140}]), "BVH has 100"),
        (_doc(phases=[{"kind": "stroke", "start": 20, "end": 28, "apex": 35}]), "apex"),
        (_doc(phases=[{"kind": "wave", "start": 20, "end": 28}]), "not one of"),
        (_doc(phases=[{"kind": "preparation", "start": 10, "end": 20}]), "no stroke"),
        (
            _doc(
                phases=[
                    {"kind": "stroke", "start": 20, "end": 28},
                    {"kind": "hold", "start": 25, "end": 30},
                ]
            ),
            "overlaps",
        ),
        ({"format": "other"}, "not a gesture annotation"),
        (_doc() | {"version": 9}, "version"),
    ],
)
def test_bad_annotation_files(tmp_path: Path, doc: dict, match: str) -> None:
    p = tmp_path / "a.gestures.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=match):
        read_annotation(p, frames=100)


def test_not_json_annotation(tmp_path: Path) -> None:
    p = tmp_path / "a.json"
    p.write_text("{nope")
    with pytest.raises(InputError, match="not JSON"):
        read_annotation(p)


def test_bad_parameters() -> None:
    from cgvr.core.skeleton import Skeleton

    with pytest.raises(InputError):
        AnnotateParams(still_speed=-1)
    handless = Motion.rest(Skeleton(["root", "a"], [-1, 0], np.zeros((2, 3))), 8)
    with pytest.raises(InputError, match="no hand joints"):
        annotate_motion(handless, AnnotateParams(hands=("Paw",)))


def test_csv_annotation_round_trip_is_found_beside_the_bvh_and_reads_like_the_json(
    tmp_path: Path,
) -> None:
    """The CSV (columns gesture_id, phase, start, end, apex) holds what the JSON holds: read
    back with Python's csv module (independent of our reader) and through load_database."""
    import csv

    db = default_databases()[0]
    bvh = tmp_path / "talk.bvh"
    write_gesture_bvh(bvh, db.motion)
    p = write_annotation(tmp_path / "talk.gestures.csv", db.phrases, db.motion.num_frames, 30.0)
    lines = p.read_text().splitlines()
    assert f"# frames: {db.motion.num_frames}" in lines
    rows = list(csv.DictReader(ln for ln in lines if not ln.startswith("#")))
    assert list(rows[0]) == ["gesture_id", "phase", "start", "end", "apex"]
    want = [(g.name, ph.kind, ph.start, ph.end, ph.apex) for g in db.phrases for ph in g.phases]
    got = [
        (r["gesture_id"], r["phase"], int(r["start"]), int(r["end"]),
         int(r["apex"]) if r["apex"] else None)
        for r in rows
    ]  # fmt: skip
    assert got == want
    loaded = load_database(bvh)  # no JSON beside it: the CSV is found
    assert loaded.meta["annotation"].endswith("talk.gestures.csv")
    assert [[p.to_dict() for p in g.phases] for g in loaded.phrases] == [
        [p.to_dict() for p in g.phases] for g in db.phrases
    ]
    # a spreadsheet's CSV: no comment lines, columns reordered, an extra column, CRLF
    sheet = tmp_path / "sheet.csv"
    sheet.write_text(
        "apex,end,start,phase,gesture_id,note\r\n,20,10,preparation,g1,x\r\n27,28,20,stroke,g1,\r\n"
        ",40,28,retraction,g1,\r\n"
    )
    phrases, header = read_annotation(sheet, frames=100)
    assert [(g.name, g.start, g.end) for g in phrases] == [("g1", 10, 40)]
    assert phrases[0].stroke.apex == 27 and "frames" not in header


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("gesture_id,phase,start\ng,stroke,1\n", "missing column.*end"),
        ("gesture_id,phase,start,end,apex\ng,stroke,a,9,\n", "line 2: start must be a frame"),
        ("gesture_id,phase,start,end,apex\ng,stroke,1.5,9,\n", "whole frame"),
        ("gesture_id,phase,start,end,apex\ng,wave,1,9,\n", "line 2: phase 'wave'"),
        ("gesture_id,phase,start,end,apex\ng,hold,1,9,3\n", "only strokes have an apex"),
        ("gesture_id,phase,start,end,apex\n,stroke,1,9,\n", "empty gesture_id"),
        ("# frames: 120\ngesture_id,phase,start,end,apex\ng,stroke,1,9,\n", "120 frames but"),
        ("gesture_id,phase,start,end,apex\ng,stroke,90,140,100\n", "BVH has 100"),
        ("# frames: many\n", "frames must be a whole number"),
        ("# just a comment\n", "no header row"),
        ("gesture_id,phase,start,end,apex\ng,stroke,9,3,\n", "empty"),
    ],
)
def test_bad_csv_annotations(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "a.gestures.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        read_annotation(p, frames=100)


def fuzz_annotation_csv(data: bytes) -> None:
    """Fuzz target (for fuzz/targets.py): any bytes are either a valid annotation or one
    InputError; never another exception."""
    import contextlib

    from cgvr.gesture.annotate import parse_annotation, parse_annotation_csv

    text = data.decode("utf-8", errors="replace")
    with contextlib.suppress(InputError):
        parse_annotation(parse_annotation_csv(text), frames=200)


def test_fuzz_target_for_the_csv_reader() -> None:
    from hypothesis import given, settings
    from hypothesis import strategies as st

    row = st.tuples(
        st.sampled_from(["g1", "g2", "", "x,y"]),
        st.sampled_from(["preparation", "stroke", "hold", "retraction", "wave", ""]),
        st.one_of(st.integers(-5, 250).map(str), st.sampled_from(["", "nan", "1e9", "a"])),
        st.one_of(st.integers(-5, 250).map(str), st.sampled_from(["", "inf", "2.5"])),
        st.one_of(st.integers(-5, 250).map(str), st.just("")),
    ).map(",".join)
    head = st.sampled_from(
        ["gesture_id,phase,start,end,apex", "phase,gesture_id,end,start", "a,b", "# frames: 7"]
    )

    @settings(max_examples=300, deadline=None)
    @given(head, st.lists(row, max_size=8), st.binary(max_size=40))
    def run(h: str, rows: list[str], noise: bytes) -> None:
        fuzz_annotation_csv(("\n".join([h, *rows]) + "\n").encode())
        fuzz_annotation_csv(noise)

    run()
