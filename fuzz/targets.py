"""The fuzz targets: every file format cgvr reads, each with real seed samples.

A target reads one file (the bytes a case makes, written to a temporary file with the format's
suffix) through the same public function the CLI and the studio use. Seeds are generated here
(so the short run in the test suite needs nothing outside the repo) plus, where present, the real
samples in ../shared/data.

The contract every target is held to: the only exception that escapes is
:class:`cgvr.core.errors.InputError` (with a message); no hang, no recursion error, no memory
blow-up.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("CGVR_SHARED_DATA", ROOT.parent / "shared" / "data"))
MAX_SEED_BYTES = 256 << 10


@dataclass(frozen=True)
class Target:
    """One format: how to read a file of it, and its seeds."""

    name: str
    suffix: str
    read: Callable[[Path], object]
    seeds: Callable[[], list[bytes]]
    text: bool = False  # a text format: mutations also edit numbers and brackets


def _shared(pattern: str, limit: int = 6) -> list[bytes]:
    if not SHARED.is_dir():
        return []
    found = sorted(p for p in SHARED.glob(pattern) if p.stat().st_size <= MAX_SEED_BYTES)
    return [p.read_bytes() for p in found[:limit]]


# -- seeds made here ------------------------------------------------------------------------------


def _motion():  # type: ignore[no-untyped-def]
    from cgvr.core.skeleton import Motion, Skeleton
    from cgvr.core.transforms import euler_to_quat

    sk = Skeleton(["Hips", "Spine", "Head", "LeftArm"], [-1, 0, 1, 1],
                  [[0, 1, 0], [0, 0.2, 0], [0, 0.3, 0], [0.2, 0.25, 0]])  # fmt: skip
    t = np.linspace(0, 1, 6)
    rot = np.tile([0.0, 0.0, 0.0, 1.0], (6, 4, 1))
    rot[:, 3] = euler_to_quat(np.stack([20 * t, 0 * t, 40 * t], 1), "ZXY", degrees=True)
    trans = np.broadcast_to(sk.offsets, (6, 4, 3)).copy()
    trans[:, 0, 0] = t
    return Motion(sk, 1 / 30, rot, trans)


def _tmp_bytes(write: Callable[[Path], object], suffix: str) -> bytes:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"seed{suffix}"
        write(p)
        return p.read_bytes()


def bvh_seeds() -> list[bytes]:
    from cgvr.core.exchange.bvh import write_bvh

    return [_tmp_bytes(lambda p: write_bvh(_motion(), p), ".bvh"), *_shared("mocap/*.bvh", 2)]


def audio_seeds() -> list[bytes]:
    from cgvr.core.audio import save_audio

    x = (0.3 * np.sin(np.linspace(0, 200, 4000))).astype(np.float32)[:, None]
    out = [_tmp_bytes(lambda p, s=s: save_audio(p, x, 16000), s) for s in (".wav", ".flac", ".ogg")]
    return out + _shared("speech/*.wav", 1)


def textgrid_seeds() -> list[bytes]:
    from cgvr.speech.textgrid import write_textgrid

    tiers = {"words": [(0.0, 0.4, "hello"), (0.4, 0.9, "there")],
             "phones": [(0.0, 0.1, "HH"), (0.1, 0.4, "AH0"), (0.4, 0.9, "DH")]}  # fmt: skip
    return [_tmp_bytes(lambda p: write_textgrid(p, tiers, 1.0), ".TextGrid"),
            *_shared("speech/*.TextGrid", 2)]  # fmt: skip


def collada_seeds() -> list[bytes]:
    from cgvr.collada.samples import morph_dae, tube_dae

    return [tube_dae(3, rings_per_joint=2, sides=6, frames=4), morph_dae(),
            *_shared("collada/**/*.dae", 3)]  # fmt: skip


def zae_seeds() -> list[bytes]:
    from cgvr.collada.samples import tube_dae

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("manifest.xml", "<dae_root>./tube.dae</dae_root>")
        zf.writestr("tube.dae", tube_dae(2, rings_per_joint=2, sides=5, frames=3))
    return [buf.getvalue()]


def _small_mesh():  # type: ignore[no-untyped-def]
    from cgvr.core.mesh import Mesh

    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    tri = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])
    return Mesh("tet", pos, tri)


def glb_seeds() -> list[bytes]:
    from cgvr.core.exchange.gltf import write_glb

    m = _motion()
    return [
        _tmp_bytes(lambda p: write_glb(p, [_small_mesh()]), ".glb"),
        _tmp_bytes(lambda p: write_glb(p, [], skeleton=m.skeleton, motions=[m]), ".glb"),
    ]


def obj_seeds() -> list[bytes]:
    from cgvr.core.exchange.obj import write_obj

    return [_tmp_bytes(lambda p: write_obj(p, _small_mesh()), ".obj")]


def ply_seeds() -> list[bytes]:
    from cgvr.core.exchange.ply import write_ply

    return [_tmp_bytes(lambda p, b=b: write_ply(p, _small_mesh(), binary=b), ".ply")
            for b in (True, False)]  # fmt: skip


def prefab_seeds() -> list[bytes]:
    return [(ROOT / "src/cgvr/ecs/game/prefabs.toml").read_bytes()]


def profile_seeds() -> list[bytes]:
    from cgvr.face import default_profile_dict

    return [json.dumps(default_profile_dict(), indent=1).encode()]


def artwork_seeds() -> list[bytes]:
    records = json.loads((ROOT / "src/cgvr/chromakey/data/artworks.json").read_text())
    records = records if isinstance(records, list) else records.get("artworks", [records])
    return [json.dumps(records[0], indent=1).encode()]


def manifest_seeds() -> list[bytes]:
    return [b"input,output,transcript,face_emphasis\nline1.wav,one,hello there,0.2\n"
            b'line2.wav,,"a line, with a comma",\n']  # fmt: skip


def image_seeds() -> list[bytes]:
    from PIL import Image

    img = Image.fromarray((np.arange(48 * 32 * 3) % 251).astype(np.uint8).reshape(32, 48, 3))
    out = []
    for fmt in ("PNG", "JPEG", "BMP"):
        buf = io.BytesIO()
        img.save(buf, format=fmt)
        out.append(buf.getvalue())
    return out


@cache
def _small_graph():  # type: ignore[no-untyped-def]
    from cgvr.gesture import GraphParams, build_motion_graph, generate_database

    db = generate_database("neutral", duration=12.0, seed=1)
    return build_motion_graph([db], GraphParams(threshold=0.3))


def _annotation_seeds(suffix: str) -> list[bytes]:
    from cgvr.gesture import generate_database, write_annotation

    db = generate_database("neutral", duration=8.0, seed=2)
    m = db.motion
    return [_tmp_bytes(lambda p: write_annotation(p, db.phrases, m.num_frames, m.fps), suffix)]


def annotation_seeds() -> list[bytes]:
    return _annotation_seeds(".json")


def annotation_csv_seeds() -> list[bytes]:
    return _annotation_seeds(".csv")


def gmg_seeds() -> list[bytes]:
    from cgvr.gesture import save_profile

    return [_tmp_bytes(lambda p: save_profile(_small_graph(), p), ".gmg")]


def bsprofile_seeds() -> list[bytes]:
    from cgvr.bodyspeech import make_profile, profile_bytes

    return [profile_bytes(make_profile("fuzz")), profile_bytes(make_profile("g", _small_graph()))]


def templates_seeds() -> list[bytes]:
    from cgvr.expression.recognize import _data

    return [Path(str(_data("templates_basic.json"))).read_bytes()]


def meta_seeds() -> list[bytes]:
    from cgvr.core.mesh import Mesh
    from cgvr.talkinghead.meta import diff_meta, format_meta, mesh_to_meta

    m = _small_mesh()
    colors = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
    base = mesh_to_meta(Mesh("tet", m.positions, m.triangles, colors=colors), "tet")
    moved = m.positions.copy()
    moved[3] += 0.25
    variant = mesh_to_meta(Mesh("tet", moved, m.triangles, colors=colors), "tet2")
    return [format_meta(base).encode(), diff_meta(base, variant).encode()]


# -- readers --------------------------------------------------------------------------------------


def read_collada(p: Path) -> object:
    from cgvr.collada import load_collada

    return load_collada(p)


def read_prefabs(p: Path) -> object:
    import cgvr.ecs.game.components  # noqa: F401  (registers the game's component types)
    from cgvr.ecs.prefab import load_prefabs

    return load_prefabs(p)


def read_manifest(p: Path) -> object:
    from cgvr.batch.inputs import read_manifest as read
    from cgvr.batch.registry import get_job

    for name in ("line1.wav", "line2.wav"):  # the files the seed names, so rows can resolve
        (p.parent / name).write_bytes(b"")
    return read(p, get_job("lipsync"))


def _reader(module: str, name: str) -> Callable[[Path], object]:
    def read(p: Path) -> object:
        import importlib

        return getattr(importlib.import_module(module), name)(p)

    read.__name__ = f"{module}.{name}"
    return read


@cache
def targets() -> dict[str, Target]:
    """Every target by name."""
    ts = [
        Target("bvh", ".bvh", _reader("cgvr.core.exchange.bvh", "read_bvh"), bvh_seeds, True),
        Target("audio-wav", ".wav", _reader("cgvr.core.audio", "load_audio"), audio_seeds),
        Target("textgrid", ".TextGrid", _reader("cgvr.speech.textgrid", "read_textgrid"),
               textgrid_seeds, True),
        Target("collada", ".dae", read_collada, collada_seeds, True),
        Target("zae", ".zae", read_collada, zae_seeds),
        Target("glb", ".glb", _reader("cgvr.core.exchange.gltf", "read_glb"), glb_seeds),
        Target("obj", ".obj", _reader("cgvr.core.exchange.obj", "read_obj"), obj_seeds, True),
        Target("ply", ".ply", _reader("cgvr.core.exchange.ply", "read_ply"), ply_seeds),
        Target("ecs-prefabs", ".toml", read_prefabs, prefab_seeds, True),
        Target("viseme-profile", ".json", _reader("cgvr.face", "load_profile"), profile_seeds,
               True),
        Target("artwork", ".json", _reader("cgvr.chromakey.catalogue", "load_artwork"),
               artwork_seeds, True),
        Target("batch-manifest", ".csv", read_manifest, manifest_seeds, True),
        Target("image", ".png", _reader("cgvr.chromakey.media", "read_image"), image_seeds),
        Target("gesture-annotation", ".json", _reader("cgvr.gesture", "read_annotation"),
               annotation_seeds, True),
        Target("gesture-annotation-csv", ".csv", _reader("cgvr.gesture", "read_annotation"),
               annotation_csv_seeds, True),
        Target("gmg-profile", ".gmg", _reader("cgvr.gesture", "load_profile"), gmg_seeds),
        Target("bodyspeech-profile", ".bsprofile",
               _reader("cgvr.bodyspeech", "read_bodyspeech_profile"), bsprofile_seeds),
        Target("meta-file", ".meta", _reader("cgvr.talkinghead.meta", "read_meta"), meta_seeds,
               True),
        Target("expression-templates", ".json",
               _reader("cgvr.expression.method", "load_templates"), templates_seeds, True),
    ]  # fmt: skip
    return {t.name: t for t in ts}


__all__ = ["Target", "targets"]
