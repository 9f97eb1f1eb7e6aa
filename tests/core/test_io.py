from __future__ import annotations

from pathlib import Path

import pytest

from cgvr.core.errors import InputError, TooLargeError
from cgvr.core.io import (
    atomic_write,
    check_size,
    read_text_limited,
    safe_filename,
    sniff_format,
    write_text_atomic,
)


def test_atomic_write_replaces_only_on_success(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    write_text_atomic(target, "first")
    with pytest.raises(RuntimeError), atomic_write(target, "w") as fh:
        fh.write("half of the second")
        raise RuntimeError("the writer failed midway")
    assert target.read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]  # no temp file left


def test_atomic_write_failure_leaves_no_new_file(tmp_path: Path) -> None:
    target = tmp_path / "new.bin"
    with pytest.raises(ValueError), atomic_write(target) as fh:
        fh.write(b"partial")
        raise ValueError
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_gives_ordinary_permissions(tmp_path: Path) -> None:
    import os

    umask = os.umask(0o022)
    try:
        fresh = tmp_path / "fresh.txt"
        write_text_atomic(fresh, "x")
        assert fresh.stat().st_mode & 0o777 == 0o644
        kept = tmp_path / "kept.txt"
        kept.write_text("old")
        kept.chmod(0o640)
        write_text_atomic(kept, "new")
        assert kept.stat().st_mode & 0o777 == 0o640
    finally:
        os.umask(umask)


def test_atomic_write_refuses_missing_folder_and_folder_target(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        write_text_atomic(tmp_path / "nope" / "x.txt", "x")
    with pytest.raises(InputError, match="is a folder"):
        write_text_atomic(tmp_path, "x")


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("../../etc/passwd", "passwd"),
        ("..\\..\\windows\\system32.dll", "system32.dll"),
        ("my talk (final).wav", "my_talk_final_.wav"),
        ("Ünïcödé.bvh", "Unicode.bvh"),
        (".hidden", "hidden"),
        ("", "upload"),
        ("/", "upload"),
    ],
)
def test_safe_filename(name: str, expected: str) -> None:
    assert safe_filename(name) == expected


def test_safe_filename_caps_length() -> None:
    assert len(safe_filename("a" * 5000 + ".wav")) <= 110


def test_check_size() -> None:
    check_size(10, 10)
    with pytest.raises(TooLargeError, match="limit"):
        check_size(11 * 1024 * 1024, 10 * 1024 * 1024, "upload")


def test_read_text_limited_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_text_limited(tmp_path / "missing.bvh")
    bad = tmp_path / "latin1.txt"
    bad.write_bytes(b"caf\xe9")
    with pytest.raises(InputError, match="not a UTF-8"):
        read_text_limited(bad)
    bom = tmp_path / "bom.txt"
    bom.write_bytes(b"\xef\xbb\xbfHIERARCHY")
    assert read_text_limited(bom) == "HIERARCHY"


@pytest.mark.parametrize(
    ("head", "kind"),
    [
        (b"RIFF\x24\x00\x00\x00WAVEfmt ", "wav"),
        (b"fLaC\x00\x00", "flac"),
        (b"OggS\x00\x02", "ogg"),
        (b"glTF\x02\x00\x00\x00", "glb"),
        (b"\x89PNG\r\n\x1a\n\x00", "png"),
        (b"\xff\xd8\xff\xe0", "jpeg"),
        (b"\xef\xbb\xbfHIERARCHY\nROOT Hips", "bvh"),
        (b'<?xml version="1.0"?>\n<COLLADA xmlns=', "collada"),
        (b"ply\nformat ascii 1.0\n", "ply"),
        (b"# cube\nv 0 0 0\nv 1 0 0\n", "obj"),
        (b'{"asset": {"version": "2.0"}}', "json"),
        (b'[{"frame": 0, "keys": ["left"]}]', "json"),
        (b"RIFF\x24\x00\x00\x00AVI LIST", None),
        (b"PK\x03\x04\x14\x00", "zip"),
        ('<?xml version="1.0"?><COLLADA>'.encode("utf-16"), "collada"),
        (b"hello world", None),
        (b"", None),
    ],
)
def test_sniff_format(head: bytes, kind: str | None) -> None:
    assert sniff_format(head) == kind


def test_sniff_format_on_real_files(shared_data: Path) -> None:
    assert sniff_format((shared_data / "speech" / "LJ050-0276.wav").read_bytes()[:64]) == "wav"
    assert sniff_format((shared_data / "mocap" / "141_16.bvh").read_bytes()[:64]) == "bvh"
    glb = shared_data / "characters" / "RobotExpressive" / "RobotExpressive.glb"
    assert sniff_format(glb.read_bytes()[:64]) == "glb"


def test_sniff_format_knows_csv_text() -> None:
    from cgvr.core.io import sniff_format

    assert sniff_format(b"# frames: 10\ngesture_id,phase,start,end,apex\nb,stroke,1,5,3\n") == "csv"
    assert sniff_format("name,height\nAnna Łódź,174\n".encode()) == "csv"
    assert sniff_format("a,b\n\u00e9".encode()[:-1]) == "csv"  # a character cut at the end
    assert sniff_format(b"just words, no\x00 table") is None
    assert sniff_format(b"plain text without commas\n") is None
    assert sniff_format(b'{"a": 1,\n "b": 2}') == "json"
