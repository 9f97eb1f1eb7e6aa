"""The paper's method against brute-force references: normalization, templates (class means),
summed distances, nearest wins, margin, the adaptive rule, weights, the templates file."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cgvr.core.errors import InputError
from cgvr.expression import (
    CLASSES,
    POINT_SETS,
    adapt_templates,
    classify,
    default_templates,
    learn_point_weights,
    load_templates,
    margin_confidence,
    normalize_points,
    read_set,
    sample_dir,
    templates_from_dict,
    train_templates,
    with_weights,
)
from cgvr.expression.method import EYE_LEFT_AT, EYE_RIGHT_AT
from cgvr.expression.points import EYE_LEFT


@pytest.fixture(scope="module")
def faces():
    return read_set(sample_dir())


def _face(rng: np.random.Generator) -> np.ndarray:
    base = default_templates("full").means["neutral"]  # a plausible face in the frame
    pts = np.full((68, 2), 128.0)
    pts[list(POINT_SETS["full"])] = base
    pts[27:36] = pts[list(range(36, 48))].mean(axis=0) + rng.normal(0, 5, (9, 2))
    return pts + rng.normal(0, 1.0, pts.shape)


def test_normalization_puts_the_eye_centres_on_the_frame_points() -> None:
    """Eye centre = the midpoint of the eye's corners (36/39, 42/45)."""
    rng = np.random.default_rng(1)
    q = normalize_points(_face(rng) * 3.1 + 40)
    assert np.allclose((q[36] + q[39]) / 2, EYE_LEFT_AT, atol=1e-9)
    assert np.allclose((q[42] + q[45]) / 2, EYE_RIGHT_AT, atol=1e-9)
    # with a corner missing, the lid contour's mean stands in for that eye
    p = _face(rng)
    p[39] = np.nan
    q = normalize_points(p)
    assert np.allclose(np.nanmean(q[list(EYE_LEFT)], axis=0), EYE_LEFT_AT, atol=1e-9)


def test_lid_motion_does_not_move_the_frame() -> None:
    """AU5 (upper lids up) changes the lid points only: every other point stays put."""
    p = _face(np.random.default_rng(4))
    wide = p.copy()
    wide[[37, 38, 43, 44]] += [0.0, -4.0]
    diff = np.linalg.norm(normalize_points(wide) - normalize_points(p), axis=1)
    moved = [37, 38, 43, 44]
    assert np.delete(diff, moved).max() < 1e-9 and diff[moved].min() > 1


@settings(max_examples=40, deadline=None)
@given(
    angle=st.floats(-1.2, 1.2),
    scale=st.floats(0.2, 8.0),
    tx=st.floats(-500, 500),
    ty=st.floats(-500, 500),
)
def test_normalization_removes_any_similarity(
    angle: float, scale: float, tx: float, ty: float
) -> None:
    """Position, size and roll never count in the distances (the docstring's claim)."""
    p = _face(np.random.default_rng(7))
    r = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    moved = scale * p @ r.T + [tx, ty]
    assert np.allclose(normalize_points(moved), normalize_points(p), atol=1e-7)


def test_normalization_keeps_shape_changes() -> None:
    p = _face(np.random.default_rng(2))
    q = p.copy()
    q[48] += [0, -6]  # a mouth corner up: must survive normalization
    diff = np.linalg.norm(normalize_points(q) - normalize_points(p), axis=1)
    assert diff[48] > 1 and np.delete(diff, 48).max() < 1e-9


def test_templates_are_brute_force_class_means(faces) -> None:
    t = train_templates([(f.points, f.label) for f in faces], points="full")
    idx = list(POINT_SETS["full"])
    for c in CLASSES:
        mine = [normalize_points(f.points)[idx] for f in faces if f.label == c]
        ref = sum(mine) / len(mine)
        assert np.allclose(t.means[c], ref, atol=1e-9)
        assert t.counts[c] == len(mine)


def test_distances_and_label_match_a_loop(faces) -> None:
    t = train_templates([(f.points, f.label) for f in faces[::2]], points="basic")
    for f in faces[1:40:3]:
        res = classify(f.points, t)
        q = normalize_points(f.points)
        ref = {}
        for c in t.classes:
            s = 0.0
            for k, i in enumerate(t.indices):
                s += float(np.hypot(*(q[i] - t.means[c][k])))
            ref[c] = s
        assert res.distances == pytest.approx(ref, rel=1e-9)
        assert res.label == min(ref, key=ref.get)
        d = sorted(ref.values())
        assert res.confidence == pytest.approx((d[1] - d[0]) / d[1])


def test_margin_confidence_edges() -> None:
    assert margin_confidence(np.array([5.0, 5.0, 9.0])) == 0.0
    assert margin_confidence(np.array([0.0, 10.0])) == pytest.approx(1.0)


def test_a_template_classifies_its_own_mean_exactly(faces) -> None:
    t = train_templates([(f.points, f.label) for f in faces], points="basic")
    for c in t.classes:
        pts = np.full((68, 2), np.nan)
        pts[list(t.indices)] = t.means[c]
        pts[36:48] = pts[36:48]  # eyes are in the set, so normalization is the identity
        res = classify(pts, t, normalized=True)
        assert res.label == c and res.distances[c] == pytest.approx(0.0, abs=1e-9)


def test_held_out_identities_beat_chance_by_far(faces) -> None:
    from cgvr.expression import by_identity_split, classify_many

    train, test = by_identity_split(faces, 0.3, 0)
    assert not {f.identity for f in train} & {f.identity for f in test}
    t = train_templates([(f.points, f.label) for f in train])
    lab, _ = classify_many(normalize_points(np.stack([f.points for f in test])), t)
    acc = np.mean([a == f.label for a, f in zip(lab, test, strict=True)])
    assert acc > 0.45  # chance is 1/7 = 0.14; the benchmark reports the full figures


def test_adaptation_rule() -> None:
    rng = np.random.default_rng(3)
    t = default_templates("basic")
    person = rng.normal(0, 2.0, t.means["neutral"].shape)  # this face's own offset
    frames = []
    for c in ("neutral", "happiness"):
        for _ in range(3):
            x = np.full((68, 2), np.nan)
            x[list(t.indices)] = t.means[c] + person + rng.normal(0, 0.1, person.shape)
            frames.append((x, c))
    a = adapt_templates(t, frames, prior=2.0, normalized=True)
    # unseen classes move by the identity shift δ (≈ the person's offset)
    assert np.allclose(a.means["anger"] - t.means["anger"], person, atol=0.15)
    # a shown class: (prior·(T+δ) + Σx) / (prior + n) — here also ≈ T + offset
    assert np.allclose(a.means["happiness"], t.means["happiness"] + person, atol=0.15)
    # many frames: the template tends to the person's own mean
    many = [(x, c) for x, c in frames if c == "neutral"] * 200
    b = adapt_templates(t, many, prior=2.0, normalized=True)
    own = np.mean([x[list(t.indices)] for x, _ in many], axis=0)
    assert np.allclose(b.means["neutral"], own, atol=0.01)
    assert a.profile["frames"] == {"neutral": 3, "happiness": 3}
    with pytest.raises(InputError):
        adapt_templates(t, [], normalized=True)


def test_learned_weights_favour_points_that_move_with_expression(faces) -> None:
    t = train_templates([(f.points, f.label) for f in faces], points="basic")
    q = normalize_points(np.stack([f.points for f in faces]))
    w = learn_point_weights(q, [f.label for f in faces], t)
    assert w.shape == (len(t.indices),) and w.mean() == pytest.approx(1.0)
    idx = list(t.indices)
    mouth = np.mean([w[idx.index(i)] for i in (48, 54, 62, 66)])
    inner_eye = np.mean([w[idx.index(i)] for i in (39, 42)])  # near the normalization anchors
    assert mouth > inner_eye
    tw = with_weights(t, w)
    res = classify(faces[0].points, tw)
    assert res.method == "weighted"


def test_templates_file_round_trip_and_bad_files(tmp_path, faces) -> None:
    t = train_templates([(f.points, f.label) for f in faces], points="full")
    t.save(tmp_path / "t.json")
    back = load_templates(tmp_path / "t.json")
    assert back.point_set == "full" and back.classes == t.classes
    for c in t.classes:
        assert np.allclose(back.means[c], t.means[c], atol=1e-4)
    doc = json.loads((tmp_path / "t.json").read_text())
    other = dict(doc, point_set="basic")  # indices of "full" under the name "basic"
    with pytest.raises(InputError, match="another point"):
        templates_from_dict(other)
    with pytest.raises(InputError, match="retrain"):  # normalized on the lid contour
        templates_from_dict(dict(doc, version=1))
    bad = dict(doc, templates={"anger": [[1, 2]], "neutral": [[1, 2]]})
    with pytest.raises(InputError, match="shape"):
        templates_from_dict(bad)
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(InputError, match="not JSON"):
        load_templates(tmp_path / "x.json")
    with pytest.raises(InputError, match="not a cgvr"):
        templates_from_dict({"format": "something"})


def test_bad_points_and_labels() -> None:
    with pytest.raises(InputError):
        normalize_points(np.zeros((5, 2)))
    with pytest.raises(InputError, match="coincide"):
        normalize_points(np.zeros((68, 2)))
    with pytest.raises(InputError, match="unknown expression"):
        train_templates([(np.zeros((68, 2)), "bored")])
    with pytest.raises(InputError, match="point set"):
        train_templates([], points="half")


def test_adaptive_evaluation_matches_a_loop_and_never_tests_the_calibration_frame(faces) -> None:
    from cgvr.expression import by_identity_split, evaluate_adaptive

    train, test = by_identity_split(faces, 0.3, 0)
    t = train_templates([(f.points, f.label) for f in train])
    ev = evaluate_adaptive(t, test, shots="neutral")
    ref = np.zeros_like(ev.confusion)
    n_people = 0
    for ident in sorted({f.identity for f in test}):
        mine = [f for f in test if f.identity == ident]
        shot = next(f for f in mine if f.label == "neutral")
        prof = adapt_templates(t, [(shot.points, "neutral")])
        n_people += 1
        for f in mine:
            if f is shot:
                continue
            got = classify(f.points, prof).label
            ref[ev.classes.index(f.label), ev.classes.index(got)] += 1
    assert np.array_equal(ev.confusion, ref)
    assert ev.confusion.sum() == len(test) - n_people
    with pytest.raises(InputError, match="no person"):
        evaluate_adaptive(t, [f for f in test if f.label != "neutral"], shots="neutral")
