"""COLLADA → meta-files (paper 02 §2): round trip, normals, materials, diffs, the loader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cgvr.collada import load_collada, skin
from cgvr.core.errors import FileFormatError, InputError
from cgvr.talkinghead.head import (
    DEFAULT_VARIANTS,
    MetaLibrary,
    default_head,
    head_variant,
    load_head,
)
from cgvr.talkinghead.meta import (
    apply_diff,
    diff_meta,
    format_meta,
    load_meta,
    meshes_equal,
    model_to_meta,
    parse_meta,
    write_meta,
)

CTS = "collada/khronos-cts/collada/library_controllers/controller/morph"
FILES = [
    f"{CTS}/morph_two_targets/morph_two_targets.dae",
    "collada/assimp/ConcavePolygon.dae",
    "collada/pycollada/duck_polylist.dae",
    "collada/pycollada/trifans.dae",
    "collada/pycollada/tristrips.dae",
    "collada/assimp/cube_UTF16LE.dae",
]


@pytest.mark.parametrize("name", FILES)
def test_dae_meta_mesh_round_trip_equals_dae_mesh(shared_data: Path, name: str) -> None:
    import trimesh

    model = load_collada(shared_data / name)
    meta = model_to_meta(model)
    back = parse_meta(format_meta(meta))
    assert meshes_equal(back, meta)
    # the reference: the same file straight from cgvr.collada, triangles in material order
    by_geom: dict[str, list[np.ndarray]] = {}
    for i, m in enumerate(model.meshes):
        pos = skin(model, None, i)
        by_geom.setdefault(m.geometry or m.name, []).append(pos[m.indices].reshape(-1, 3))
    assert [o.name for o in back.objects] == list(by_geom)
    for o in back.objects:
        ref = np.concatenate(by_geom[o.name]).astype(np.float32)
        assert np.array_equal(o.vertices[o.indices.ravel()], ref)
        faces = np.arange(len(ref)).reshape(-1, 3)
        tm = trimesh.Trimesh(ref.astype(np.float64), faces, process=False)
        good = tm.area_faces > 1e-12
        normals = o.normals[o.indices[:, 0]]
        assert np.allclose(normals[good], tm.face_normals[good], atol=1e-5)
        assert sum(m.faces for m in o.materials) == len(o.indices)
        assert all(0 <= c <= 1 for m in o.materials for c in m.rgba)


def test_polygons_are_triangulated(shared_data: Path) -> None:
    model = load_collada(shared_data / "collada/assimp/ConcavePolygon.dae")
    text = format_meta(model_to_meta(model))
    assert "indices:" in text and "vertices:" in text
    meta = parse_meta(text)
    assert all(o.indices.shape[1] == 3 for o in meta.objects)


def test_smooth_normals_share_vertices(shared_data: Path) -> None:
    model = load_collada(shared_data / "collada/pycollada/duck_polylist.dae")
    flat, smooth = model_to_meta(model), model_to_meta(model, smooth=True)
    assert smooth.vertex_count < flat.vertex_count
    n = smooth.objects[0].normals
    assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-4)


def test_paper_sample_layout_and_precision(shared_data: Path) -> None:
    model = load_collada(shared_data / FILES[0])
    text = format_meta(model_to_meta(model), precision=2)
    lines = text.splitlines()
    assert lines[0] == "#morph_two_targets.dae"
    assert lines[1].startswith("version:1 cgvr ")  # the format version (SECURITY.md)
    lines = [lines[0], *lines[2:]]
    assert lines[1].startswith("object:") and lines[2] == "{"
    assert lines[3].startswith("  vertices:") and lines[4] == "  {"
    assert lines[5].startswith("    0 ") and lines[5].endswith("f,")
    mat = lines[lines.index("  materials:1") + 2]
    assert mat.startswith("    0 4,0.5f,0.5f,0.5f,1f,")


def test_diff_rebuilds_the_variant_exactly_and_is_smaller(
    shared_data: Path, tmp_path: Path
) -> None:
    model = load_collada(shared_data / FILES[0])
    base = model_to_meta(model)
    for target in ("cube1", "cube2"):
        var = model_to_meta(model, morph_weights={target: 1.0})
        text = diff_meta(base, var, "base.meta")
        assert len(text) < len(format_meta(var))
        write_meta(tmp_path / "base.meta", base)
        (tmp_path / f"{target}.meta").write_text(text)
        rebuilt = load_meta(
            tmp_path / f"{target}.meta", read_back := load_meta(tmp_path / "base.meta")
        )
        assert meshes_equal(rebuilt, var) and meshes_equal(read_back, base)


def test_default_head_variants_diff_small_and_exact() -> None:
    head = default_head()
    base = head_variant(head, {}, "base")
    for name in ("blink", "mouth_MBP"):
        var = head_variant(head, DEFAULT_VARIANTS[name], name)
        text = diff_meta(base, var)
        full = format_meta(var)
        assert len(text) < 0.7 * len(full), name  # real variants: only the moved part
        assert meshes_equal(apply_diff(base, parse_meta(text)), var)


def test_background_loader_gets_variants_by_name(tmp_path: Path) -> None:
    head = default_head()
    base = head_variant(head, {}, "base")
    write_meta(tmp_path / "base.meta", base)
    for name in ("blink", "yawn"):
        var = head_variant(head, DEFAULT_VARIANTS[name], name)
        (tmp_path / f"{name}.meta").write_text(diff_meta(base, var))
    (tmp_path / "broken.meta").write_text("#x\nbase:base.meta 0000\n")
    lib = MetaLibrary.open(tmp_path / "base.meta")
    assert lib.base.vertex_count == base.vertex_count  # the base is usable at once
    blink = lib.get("blink")
    assert meshes_equal(blink, head_variant(head, DEFAULT_VARIANTS["blink"], "blink"))
    lib.wait()
    assert set(lib.variants) == {"blink", "yawn"} and "broken" in lib.errors
    with pytest.raises(InputError, match="could not be loaded"):
        lib.get("broken")
    with pytest.raises(InputError, match="no variant"):
        lib.get("smile")
    seq = MetaLibrary.open(tmp_path / "base.meta", background=False)
    assert set(seq.variants) == {"blink", "yawn"}
    assert seq.times.all_variants >= seq.times.base
    h = lib.head()
    assert set(h.morph_names) == {"blink", "yawn"}


def test_user_collada_head_with_morphs(shared_data: Path) -> None:
    h = load_head(shared_data / FILES[0])
    assert h.morph_names == ["cube1", "cube2"]


# ----------------------------------------------------------------------- bad input

GOOD = """#t.dae
object:tri
{
  vertices:3
  {
    0 0f,0f,0f,
    1 1f,0f,0f,
    2 0f,1f,0f,
  }
  normals:3
  {
    0 0f,0f,1f,
    1 0f,0f,1f,
    2 0f,0f,1f,
  }
  indices:1
  {
    0 0,1,2,
  }
  materials:1
  {
    0 1,0.5f,0.5f,0.5f,1f,
  }
}
"""


def test_good_minimal_file_parses() -> None:
    m = parse_meta(GOOD)
    assert m.vertex_count == 3 and m.triangle_count == 1


@pytest.mark.parametrize(
    ("broken", "message"),
    [
        (GOOD.replace("vertices:3", "vertices:4"), "announces 4 rows"),
        (GOOD.replace("0 1,0.5f", "0 2,0.5f"), "must add up"),
        (GOOD.replace("0 0,1,2,", "0 0,1,7,"), "only 3 vertices"),
        (GOOD.replace("1 1f,0f,0f,", "1 1f,zz,0f,"), "not numbers"),
        (GOOD.replace("1 1f,0f,0f,", "1 1f,0f,"), "needs an index and 3"),
        (GOOD.replace("normals:3", "normals:2").replace("    2 0f,0f,1f,\n", ""), "normals for"),
        (GOOD.replace("#t.dae\n", ""), "starts with"),
        (GOOD[: GOOD.index("indices")], "ends inside"),
        ("", "starts with"),
        (GOOD.replace("  materials:1\n  {\n    0 1,0.5f,0.5f,0.5f,1f,\n  }\n", ""), "lacks"),
    ],
)
def test_broken_meta_files_name_their_defect(broken: str, message: str) -> None:
    with pytest.raises(FileFormatError, match=message):
        parse_meta(broken)


def test_diff_against_the_wrong_base_is_refused(shared_data: Path) -> None:
    model = load_collada(shared_data / FILES[0])
    base = model_to_meta(model)
    var = model_to_meta(model, morph_weights={"cube1": 1.0})
    diff = parse_meta(diff_meta(base, var, "base.meta"))
    other = parse_meta(GOOD)
    with pytest.raises(FileFormatError, match=r"made against base\.meta"):
        apply_diff(other, diff)


def test_unknown_morph_is_refused(shared_data: Path) -> None:
    with pytest.raises(InputError, match="cube1, cube2"):
        model_to_meta(load_collada(shared_data / FILES[0]), morph_weights={"smile": 1})


def test_users_gltf_head_speaks_through_a_profile(shared_data: Path) -> None:
    from cgvr.face import profile_from_dict
    from cgvr.face.profile import CATEGORY_NAMES
    from cgvr.talkinghead import TalkingHead, render_offline

    head = load_head(shared_data / "characters/RobotExpressive/RobotExpressive.glb")
    assert {"Angry", "Surprised", "Sad"} <= set(head.morph_names)
    visemes = {c: {"neutral": {"Surprised": 0.6}} for c in CATEGORY_NAMES[1:]}
    visemes[CATEGORY_NAMES[0]] = {"neutral": {}}
    prof = profile_from_dict({"blendshapes": ["Surprised"], "visemes": visemes})
    (_, _), r = render_offline("Hello.", TalkingHead(head, prof), idle=False)
    assert r.animation.names == ["Surprised"] and r.animation.weights.max() > 0.5
    with pytest.raises(InputError, match="jawOpen"):
        TalkingHead(head)  # the default profile's ARKit morphs are not on this head
