"""The generated faces: renders the detector finds, landmarks from the mesh, the recipes."""

from __future__ import annotations

import numpy as np

from cgvr.expression import RECIPES, detect_landmarks, interocular


def test_recipes_use_real_ict_shapes(shared_data) -> None:
    from cgvr.expression.synth import load_face_model

    model = load_face_model(shared_data)
    assert len(model.shapes) >= 53 and model.landmarks.shape == (68,)
    for c, r in RECIPES.items():
        assert "AU" in str(r["aus"]), c
        for base in r["shapes"]:  # type: ignore[union-attr]
            assert base + "_L" in model.shapes or base in model.shapes, (c, base)


def test_a_render_is_found_by_the_detector_and_its_truth_is_on_the_face(shared_data) -> None:
    from cgvr.expression.synth import load_face_model, random_identity, random_scene, render_face

    model = load_face_model(shared_data)
    rng = np.random.default_rng(11)
    face = render_face(model, random_identity(model, 99), "surprise", random_scene(rng), rng=rng)
    assert face.image.shape == (320, 320, 3)
    found = detect_landmarks(face.image)
    assert len(found) == 1
    err = np.linalg.norm(found[0].points - face.landmarks68, axis=1) / interocular(face.landmarks68)
    assert np.median(err) < 0.1
    # the recipe moved the mesh: surprise opens the mouth against the same person's neutral
    rng = np.random.default_rng(11)
    calm = render_face(model, random_identity(model, 99), "neutral", random_scene(rng), rng=rng)
    gap = lambda p: np.linalg.norm(p[66] - p[62]) / interocular(p)  # noqa: E731
    assert gap(face.landmarks68) > gap(calm.landmarks68) + 0.1
