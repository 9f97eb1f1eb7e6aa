"""generate(): speech → body + face on the avatar, checked against independent references."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bodyspeech_helpers import SAMPLE, needs_gesture
from scipy.spatial.transform import Rotation, Slerp

from cgvr.bodyspeech import (
    CLIP,
    BodySpeechParams,
    check_transcript,
    generate,
    retarget,
    sample_motion,
    write_bodyspeech_bvh,
    write_bodyspeech_glb,
    write_timeline,
)
from cgvr.core.errors import InputError
from cgvr.core.exchange.bvh import read_bvh
from cgvr.core.exchange.gltf import read_glb
from cgvr.core.skeleton import Motion, Skeleton, forward_kinematics
from cgvr.face.avatar import load_avatar
from cgvr.speech import TranscriptMismatch


@pytest.fixture(scope="module")
def face_only(sample_speech):  # type: ignore[no-untyped-def]
    x, rate = sample_speech
    return generate(x, SAMPLE, sample_rate=rate, params=BodySpeechParams(gestures=False))


def test_face_only_body_rests_and_the_head_carries_the_idle_motion(face_only) -> None:  # type: ignore[no-untyped-def]
    r = face_only
    av = load_avatar()
    assert r.motion.num_frames == len(r.times) == len(r.morph_weights)
    assert r.morph_weights.shape[1] == len(av.morph_names) == len(r.morph_names)
    assert np.all((r.morph_weights >= 0) & (r.morph_weights <= 1))
    head = av.skeleton.index("Head")
    others = np.delete(r.motion.rotations, head, axis=1)
    assert np.allclose(np.abs(others[..., 3]), 1.0)  # identity everywhere but the head
    # the head: the face's idle (pitch, yaw, roll) in degrees, checked with SciPy's Euler
    want = Rotation.from_euler("XYZ", r.face.head, degrees=True)
    got = Rotation.from_quat(r.motion.rotations[:, head])
    assert np.allclose((want.inv() * got).magnitude(), 0.0, atol=1e-9)
    assert r.summary()["accents"] == len(r.analysis.accents) > 3
    assert set(r.timings) == {"speech", "gesture", "face", "combine"}


def test_pose_at_matches_scipy_slerp_and_fk(face_only) -> None:  # type: ignore[no-untyped-def]
    r = face_only
    m = r.motion
    k = 40
    t = (k + 0.3) * m.frame_time
    got = r.pose_at(t)
    j = m.skeleton.index("Head")
    slerp = Slerp([k, k + 1], Rotation.from_quat(m.rotations[[k, k + 1], j]))
    want_local = slerp([k + 0.3]).as_quat()[0]
    rot, _ = sample_motion(m, np.array([t]))
    assert np.allclose(np.abs(np.dot(rot[0, j], want_local)), 1.0, atol=1e-9)
    exact = forward_kinematics(m.skeleton, m.rotations[k], m.translations[k])
    assert np.allclose(r.pose_at(k * m.frame_time), exact, atol=1e-12)
    assert got.shape == (m.skeleton.num_joints, 4, 4)


def test_glb_has_body_and_face_in_one_clip(face_only, tmp_path: Path, gltf_validate) -> None:  # type: ignore[no-untyped-def]
    path = write_bodyspeech_glb(tmp_path / "out.glb", face_only)
    assert "export" in face_only.timings
    doc = read_glb(path)
    clips = {a.name: a for a in doc.animations}
    assert set(clips) == {CLIP, f"{CLIP}_oculus"}
    paths = {c.path for c in clips[CLIP].channels}
    assert {"rotation", "weights"} <= paths  # one clip: a player starts body and face together
    weights = next(c for c in clips[CLIP].channels if c.path == "weights")
    assert np.allclose(
        weights.values.reshape(len(face_only.times), -1), face_only.morph_weights, atol=1e-6
    )
    report = gltf_validate(path)
    assert report["numErrors"] == 0, report


def test_bvh_side_output_reads_back(face_only, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    path = write_bodyspeech_bvh(tmp_path / "b.bvh", face_only)
    back = read_bvh(path)
    assert back.num_frames == face_only.motion.num_frames
    names = face_only.motion.skeleton.names
    assert sorted(back.skeleton.names) == sorted(names)  # BVH lists joints depth first
    order = [back.skeleton.index(n) for n in names]
    a = forward_kinematics(back.skeleton, back.rotations, back.translations)[..., :3, 3] * 0.01
    a = a[:, order]
    b = forward_kinematics(
        face_only.motion.skeleton, face_only.motion.rotations, face_only.motion.translations
    )[..., :3, 3]
    assert np.abs(a - b).max() < 1e-4


def test_timeline_json(face_only, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import json

    doc = json.loads(write_timeline(tmp_path / "t.json", face_only).read_text())
    assert doc["format"] == "cgvr-bodyspeech-timeline"
    assert len(doc["accents"]) == len(face_only.analysis.accents)
    assert doc["visemes"] and doc["params"]["gestures"] is False


def _stressed_jaw(result) -> float:  # type: ignore[no-untyped-def]
    """Mean of the per-vowel jaw maximum over the vowels that carry an accent."""
    k = result.morph_names.index("jawOpen")
    peaks = []
    for v in result.face.visemes:
        if v.accent is not None:
            sel = (result.times >= v.start) & (result.times < v.end)
            if sel.any():
                peaks.append(result.morph_weights[sel, k].max())
    return float(np.mean(peaks))


def test_face_emphasis_widens_the_jaw_on_stressed_vowels(sample_speech, face_only) -> None:  # type: ignore[no-untyped-def]
    x, rate = sample_speech
    base = generate(
        x, SAMPLE, sample_rate=rate, params=BodySpeechParams(gestures=False, idle=False)
    )
    wide = generate(
        x,
        SAMPLE,
        sample_rate=rate,
        params=BodySpeechParams(gestures=False, face_emphasis=0.8, idle=False),
    )
    assert _stressed_jaw(wide) > _stressed_jaw(base) + 0.02
    # unstressed frames are untouched: the emphasis acts only on accented vowels (§3.3.3)
    k = wide.morph_names.index("jawOpen")
    plain = np.ones(len(wide.times), bool)
    for v in wide.face.visemes:
        if v.accent is not None:
            plain &= (wide.times < v.start - 0.1) | (wide.times >= v.end + 0.1)
    assert np.allclose(wide.morph_weights[plain, k], base.morph_weights[plain, k], atol=1e-9)


def test_lower_strength_threshold_gives_more_accents(sample_speech, face_only) -> None:  # type: ignore[no-untyped-def]
    x, rate = sample_speech
    more = generate(
        x,
        SAMPLE,
        sample_rate=rate,
        params=BodySpeechParams(gestures=False, strength_threshold=0.1, min_gap=0.1),
    )
    fewer = generate(
        x, SAMPLE, sample_rate=rate, params=BodySpeechParams(gestures=False, strength_threshold=0.9)
    )
    assert (
        len(more.analysis.accents) > len(face_only.analysis.accents) > len(fewer.analysis.accents)
    )


def test_retarget_by_joint_name() -> None:
    av = load_avatar()
    names = [
        "Hips",
        "Spine",
        "Spine1",
        "Neck",
        "Head",
        "LeftArm",
        "RightArm",
        "LeftForeArm",
        "RightForeArm",
        "LeftHand",
        "RightHand",
    ]
    parents = [-1, 0, 1, 2, 3, 2, 2, 5, 6, 7, 8]
    sk = Skeleton(
        names, np.array(parents), np.random.default_rng(0).normal(size=(11, 3)), scale=0.01
    )
    rng = np.random.default_rng(1)
    q = rng.normal(size=(5, 11, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    tr = np.broadcast_to(sk.offsets, (5, 11, 3)).copy()
    tr[:, 0] += [[0, 0, 100.0 * i] for i in range(5)]  # 1 m per frame in centimetres
    out = retarget(Motion(sk, 1 / 30, q, tr), av.skeleton)
    for n in names:
        assert np.allclose(out.rotations[:, av.skeleton.index(n)], q[:, names.index(n)])
    assert np.allclose(out.rotations[:, av.skeleton.index("LeftLeg"), 3], 1.0)
    assert np.allclose(out.translations[:, 0, 2] - av.skeleton.offsets[0, 2], np.arange(5))
    few = Skeleton(["Hips", "Foo"], np.array([-1, 0]), np.zeros((2, 3)))
    with pytest.raises(InputError, match="joint names"):
        retarget(Motion.rest(few, 3), av.skeleton)


def test_bad_parameters_and_transcripts(sample_speech) -> None:  # type: ignore[no-untyped-def]
    x, rate = sample_speech
    with pytest.raises(InputError, match="gesture-emphasis"):
        generate(x, None, sample_rate=rate, params=BodySpeechParams(gesture_emphasis=1.5))
    with pytest.raises(InputError, match="strength_threshold"):
        generate(x, None, sample_rate=rate, params=BodySpeechParams(strength_threshold=2))
    with pytest.raises(InputError, match="not in English"):
        check_transcript("Говорящие аватары нуждаются в жестах")
    with pytest.raises(InputError, match="not in English"):
        check_transcript("会说话的化身需要手势")
    assert (
        check_transcript("Café au lait, s'il vous plaît") is not None
    )  # Latin: the aligner judges
    with pytest.raises(TranscriptMismatch, match="English"):
        generate(
            x,
            "el perro come la manzana roja todos los dias en la casa de mi abuela",
            sample_rate=rate,
            params=BodySpeechParams(gestures=False),
        )
    with pytest.raises(InputError, match="sample_rate"):
        generate(x, None)


@needs_gesture
def test_gestures_drive_the_body(sample_speech) -> None:  # type: ignore[no-untyped-def]
    x, rate = sample_speech
    r = generate(x, SAMPLE, sample_rate=rate)
    assert r.placed, "the default graph placed no gesture on the sample's accents"
    av = load_avatar()
    arm = av.skeleton.index("RightForeArm")
    assert np.ptp(r.motion.rotations[:, arm], axis=0).max() > 0.05  # the arm moves
    assert "gesture" in r.timings and r.timeline_dict()["gestures"]


def test_cached_speech_reselects_accents_like_a_fresh_analysis(sample_speech) -> None:  # type: ignore[no-untyped-def]
    from cgvr.bodyspeech.pipeline import analyze_speech
    from cgvr.speech import AccentParams, analyze

    x, rate = sample_speech
    p = AccentParams(strength_threshold=0.2, min_gap=0.15)
    fresh = analyze(x, SAMPLE, p, sample_rate=rate)  # the reference: speech's own full run
    cached = analyze_speech(x, rate, SAMPLE, p)
    assert [round(a.time, 6) for a in cached.accents] == [round(a.time, 6) for a in fresh.accents]
    assert [a.strength for a in cached.accents] == pytest.approx(
        [a.strength for a in fresh.accents]
    )
    assert [a.word for a in cached.accents] == [a.word for a in fresh.accents]
    again = analyze_speech(x, rate, SAMPLE, p)
    assert again.phones == cached.phones and again is not cached


@needs_gesture
def test_gesture_sliders_hold_numerically(sample_speech) -> None:  # type: ignore[no-untyped-def]
    """Fewer accents → fewer gestures; higher gesture emphasis → stronger strokes chosen."""
    x, rate = sample_speech

    def run(**kw: float) -> object:
        return generate(x, SAMPLE, sample_rate=rate, params=BodySpeechParams(idle=False, **kw))

    base, few = run(), run(strength_threshold=0.8, min_gap=1.0)
    assert len(few.analysis.accents) < len(base.analysis.accents)
    assert 0 < len(few.placed) < len(base.placed)
    weak, strong = run(gesture_emphasis=-0.8), run(gesture_emphasis=0.8)

    def mean_strength(r) -> float:  # type: ignore[no-untyped-def]
        return float(np.mean([g.to_dict()["gp_strength"] for g in r.placed]))

    assert mean_strength(strong) > mean_strength(weak) + 0.1
    # and the body moves more: peak wrist speed of the performance
    from cgvr.core.skeleton import world_positions

    def peak_wrist_speed(r) -> float:  # type: ignore[no-untyped-def]
        p = world_positions(r.motion)[:, r.motion.skeleton.index("RightHand")]
        return float(np.percentile(np.linalg.norm(np.diff(p, axis=0), axis=1), 95) * r.fps)

    assert peak_wrist_speed(strong) > peak_wrist_speed(weak)


def test_blender_imports_the_glb(face_only, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """Blender (3.4+, headless, its bundled glTF importer) imports the glb: one armature with
    the avatar's bones, the mesh's shape keys, and animation (bone and shape-key actions) that
    lasts as long as the speech."""
    import json
    import shutil
    import subprocess

    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("Blender is not installed (the Khronos validator check above still runs)")
    glb = write_bodyspeech_glb(tmp_path / "b.glb", face_only)
    script = tmp_path / "check.py"
    script.write_text(
        "import bpy, json\n"
        "bpy.ops.wm.read_factory_settings(use_empty=True)\n"
        f"bpy.ops.import_scene.gltf(filepath={str(glb)!r})\n"
        "arm = [o for o in bpy.data.objects if o.type == 'ARMATURE']\n"
        "mesh = [o for o in bpy.data.objects if o.type == 'MESH']\n"
        "sk = mesh[0].data.shape_keys if mesh else None\n"
        "acts = {a.name: list(a.frame_range) for a in bpy.data.actions}\n"
        "curves = {a.name: len(a.fcurves) for a in bpy.data.actions}\n"
        "print('CHECK ' + json.dumps({'armatures': len(arm), 'bones': len(arm[0].data.bones) "
        "if arm else 0, 'keys': len(sk.key_blocks) if sk else 0, 'actions': acts, "
        "'curves': curves, 'fps': bpy.context.scene.render.fps}))\n"
    )
    out = subprocess.run([blender, "-b", "--factory-startup", "--python", str(script)],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    line = next((ln for ln in out.stdout.splitlines() if ln.startswith("CHECK ")), "")
    assert line, out.stdout[-2000:] + out.stderr[-2000:]
    got = json.loads(line[len("CHECK ") :])
    av = load_avatar()
    assert got["armatures"] == 1 and got["bones"] == av.skeleton.num_joints
    assert got["keys"] == len(av.morph_names) + 1  # + Blender's "Basis"
    acts = got["actions"]
    assert acts and any("bodyspeech" in name for name in acts), acts
    # the animation covers the speech: last keyframe at the duration (Blender frames at its fps)
    duration = face_only.times[-1]
    last = max(r[1] for r in acts.values())
    first = min(r[0] for r in acts.values())
    assert (last - first) / got["fps"] == pytest.approx(duration, abs=2.0 / got["fps"]), got
    # bone channels and shape-key channels both came in
    assert sum(got["curves"].values()) > av.skeleton.num_joints
