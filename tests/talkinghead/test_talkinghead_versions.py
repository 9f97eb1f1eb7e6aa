"""Meta-files and diffs carry a format version (``version:1 cgvr X`` after the ``#name``
line): a file without the line is version 1, a newer one is refused naming its writer, the
current one round-trips exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cgvr.core.errors import FileFormatError
from cgvr.core.mesh import Mesh
from cgvr.talkinghead.meta import (
    META_VERSION,
    apply_diff,
    diff_meta,
    format_meta,
    mesh_to_meta,
    meshes_equal,
    parse_meta,
    read_meta,
    write_meta,
)


def _pair():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float64)
    tri = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])
    colors = np.tile([0.8, 0.4, 0.2, 1.0], (4, 1))
    base = mesh_to_meta(Mesh("tet", pos, tri, colors=colors), "tet")
    moved = pos.copy()
    moved[3] += [0.0, 0.0, 0.5]
    variant = mesh_to_meta(Mesh("tet", moved, tri, colors=colors), "tet2")
    return base, variant


def test_written_files_carry_the_version_and_round_trip(tmp_path: Path) -> None:
    base, variant = _pair()
    p = write_meta(tmp_path / "base.meta", base)
    lines = p.read_text().splitlines()
    assert lines[0] == "#tet" and lines[1].startswith(f"version:{META_VERSION} cgvr ")
    back = read_meta(p)
    assert meshes_equal(back, base) and back.fingerprint() == base.fingerprint()
    diff = diff_meta(base, variant, "base.meta")
    head = diff.splitlines()[1:3]
    assert head[0].startswith("version:1 ") and head[1].startswith("base:")
    assert meshes_equal(apply_diff(back, parse_meta(diff)), variant)


def test_files_without_the_line_read_as_version_1() -> None:
    base, variant = _pair()
    old = [ln for ln in format_meta(base).splitlines() if not ln.startswith("version:")]
    assert meshes_equal(parse_meta("\n".join(old)), base)
    old_diff = [ln for ln in diff_meta(base, variant).splitlines() if not ln.startswith("version:")]
    assert meshes_equal(apply_diff(base, parse_meta("\n".join(old_diff))), variant)


@pytest.mark.parametrize("diff", [False, True], ids=["meta", "diff"])
def test_newer_version_refused_naming_its_writer(diff: bool, tmp_path: Path, capsys) -> None:
    from cgvr.cli import main

    base, variant = _pair()
    text = diff_meta(base, variant) if diff else format_meta(base)
    text = text.replace(f"version:{META_VERSION} cgvr ", "version:7 cgvr 9.1.0 ", 1)
    p = tmp_path / "new.meta"
    p.write_text(text)
    with pytest.raises(FileFormatError, match=r"line 2: meta-file format version 7 .* \(cgvr 9"):
        read_meta(p)
    args = ["talkinghead", "info", str(p)]
    if diff:
        write_meta(tmp_path / "base.meta", base)
        args += ["--base", str(tmp_path / "base.meta")]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2 and "upgrade cgvr" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "line,message", [("version:0", "does not exist"), ("version:x1", "whole number"),
                     ("version:99999999999999999999", "whole number")],
)  # fmt: skip
def test_bad_version_lines(line: str, message: str) -> None:
    base, _ = _pair()
    lines = format_meta(base).splitlines()
    lines[1] = line
    with pytest.raises(FileFormatError, match=message):
        parse_meta("\n".join(lines))
