"""The default avatar: built reproducibly from the sources, CMU-named, skinned, morphable."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cgvr.core.exchange.bvh import read_bvh
from cgvr.core.exchange.gltf import read_glb
from cgvr.core.transforms import euler_to_quat
from cgvr.face import default_profile, synthesize_face
from cgvr.face.avatar import OCULUS_MORPHS, avatar_path, load_avatar, write_avatar_glb
from cgvr_testing import load_script

ROOT = Path(__file__).resolve().parents[2]
ARKIT_52 = 52


@pytest.fixture(scope="module")
def avatar():  # type: ignore[no-untyped-def]
    return load_avatar()


def test_build_is_reproducible_from_the_sources(shared_data: Path) -> None:
    mod = load_script("tools/build_avatar.py")
    built = mod.build(shared_data)
    shipped = np.load(avatar_path())
    assert set(built) == set(shipped.files)
    for k, v in built.items():
        assert np.array_equal(v, shipped[k]), k


def test_helper_geometry_removed(avatar, shared_data: Path) -> None:  # type: ignore[no-untyped-def]
    groups = json.loads(
        (shared_data / "characters/mpfb2/mesh_metadata/basemesh_vertex_groups.json").read_text()
    )
    kept = set()
    for g in ("body", "helper-l-eye", "helper-r-eye", "helper-upper-teeth",
              "helper-lower-teeth", "helper-tongue"):  # fmt: skip
        for a, b in groups[g]:
            kept.update(range(a, b + 1))
    assert len(avatar.mesh.positions) == len(kept)
    assert np.bincount(avatar.part).tolist()[0] > 10_000


def test_units_axes_and_skin(avatar) -> None:  # type: ignore[no-untyped-def]
    pos = avatar.mesh.positions
    assert pos[:, 1].min() == pytest.approx(0.0, abs=1e-6)
    assert 1.5 < pos[:, 1].max() < 2.0  # metres, Y up
    jp = avatar.joint_positions
    names = avatar.skeleton.names
    assert jp[names.index("Head"), 1] > jp[names.index("Hips"), 1] > jp[names.index("LeftFoot"), 1]
    assert jp[names.index("LeftHand"), 0] > 0  # the character's left is +X, facing +Z
    nose_z = pos[avatar.part == 0][:, 2].max()
    assert nose_z > 0.05
    w = avatar.mesh.weights
    assert w.shape[1] == 4 and np.allclose(w.sum(1), 1.0, atol=1e-5) and w.min() >= 0
    assert avatar.mesh.joints.max() < len(names)


def test_skeleton_is_named_like_cmu_bvh(avatar, shared_data: Path) -> None:  # type: ignore[no-untyped-def]
    cmu = read_bvh(shared_data / "mocap/cmu_18_08_explain_hand_gestures_excerpt_30fps.bvh")
    names = cmu.skeleton.names if hasattr(cmu, "skeleton") else cmu[0].names
    assert len(avatar.skeleton.names) == 31
    assert set(avatar.skeleton.names) <= set(names)
    for j, p in enumerate(avatar.skeleton.parents):  # the same hierarchy
        if p >= 0:
            k = names.index(avatar.skeleton.names[j])
            bvh_parent = cmu.skeleton.parents[k] if hasattr(cmu, "skeleton") else cmu[0].parents[k]
            assert names[bvh_parent] == avatar.skeleton.names[p]


def test_morphs_cover_arkit_visemes_and_the_profile(avatar) -> None:  # type: ignore[no-untyped-def]
    names = avatar.morph_names
    assert len(names) == ARKIT_52 + 15
    assert set(OCULUS_MORPHS.values()) <= set(names)
    default_profile().check_morphs(names)
    jaw = avatar.mesh.morph_targets[names.index("jawOpen")].position_deltas
    moved = np.linalg.norm(jaw, axis=1) > 1e-4
    assert moved.any() and avatar.mesh.positions[moved, 1].mean() > 1.4  # the jaw is in the head
    assert jaw[moved, 1].mean() < 0  # and it opens downwards


def test_avatar_glb_validates_with_both_clips(avatar, gltf_validate, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    anim = synthesize_face([(0.1, 0.4, "AA1"), (0.4, 0.5, "M")], [(0.25, 1.0)], 0.8, fps=20)
    anim.head[:] = np.linspace([0, 0, 0], [6.0, -4.0, 2.0], len(anim.times))
    out = write_avatar_glb(tmp_path / "a.glb", anim, default_profile(), avatar)
    report = gltf_validate(out)
    assert report["numErrors"] == 0, report["messages"]
    assert report["info"]["hasSkins"] and report["info"]["maxInfluences"] == 4
    doc = read_glb(out)
    assert [m.name for m in doc.meshes[0].morph_targets] == avatar.morph_names
    clips = {m.name: m for m in doc.morph_animations}
    assert set(clips) == {"lipsync", "lipsync_oculus"}
    jaw = avatar.morph_names.index("jawOpen")
    k = int(np.argmin(np.abs(clips["lipsync"].times - 0.25)))
    assert clips["lipsync"].weights[k, jaw] == pytest.approx(anim.curve("jawOpen")[5], abs=1e-4)
    aa = avatar.morph_names.index("viseme_aa")
    assert clips["lipsync_oculus"].weights[k, aa] == pytest.approx(1.0, abs=1e-4)
    name, motion = doc.motions[0]
    assert doc.skeleton is not None and set(doc.skeleton.names) == set(avatar.skeleton.names)
    head = doc.skeleton.names.index("Head")
    q = motion.rotations[-1, head]
    ref = euler_to_quat([6.0, -4.0, 2.0], "XYZ", degrees=True)
    assert name == "lipsync" and abs(float(np.dot(q, ref))) == pytest.approx(1.0, abs=1e-5)
    assert np.allclose(motion.rotations[:, doc.skeleton.names.index("Hips")], [0, 0, 0, 1])
