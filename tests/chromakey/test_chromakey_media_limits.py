"""Hostile images under an address-space limit (as ``fuzz/run.py`` runs them; here 2 GiB): the
readers end in TooLargeError / InputError with a message, never a MemoryError or an OpenCV
traceback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REGRESSIONS = Path(__file__).resolve().parents[2] / "fuzz" / "regressions" / "image"
HUGE_IDAT = REGRESSIONS / "3911445c867f5fc2.png"  # IDAT chunk claiming a huge length
GIGAPIXELS = REGRESSIONS / "bee0055f9b171c01.png"  # BMP header claiming 190 gigapixels

_CHILD = """
import json, resource, sys
limit = 2 << 30  # the IDAT claims 3.7 GB: over the limit whatever the process holds
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
from cgvr.chromakey.media import read_image, decode_image
from cgvr.ar.video import read_image as ar_read_image
path = sys.argv[1]
out = {}
for name, fn in (("chromakey", read_image), ("ar", ar_read_image),
                 ("decode", lambda p: decode_image(open(p, "rb").read()))):
    try:
        fn(path)
        out[name] = ["ok", ""]
    except BaseException as exc:
        out[name] = [type(exc).__name__, str(exc)]
print(json.dumps(out))
"""


def _read_limited(path: Path) -> dict[str, list[str]]:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    r = subprocess.run(
        [sys.executable, "-c", _CHILD, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_huge_idat_length_is_too_large_not_memory_error() -> None:
    out = _read_limited(HUGE_IDAT)
    assert out["chromakey"][0] == "TooLargeError", out
    assert "more memory" in out["chromakey"][1]
    # from bytes in memory the short read allocates nothing: decoded or refused, no MemoryError
    assert out["decode"][0] in {"ok", "TooLargeError", "FileFormatError"}, out
    # OpenCV's own PNG reader stops at the short read: a plain "cannot decode"
    assert out["ar"][0] in {"InputError", "TooLargeError", "FileFormatError"}, out


def test_gigapixel_header_refused_by_both_readers() -> None:
    out = _read_limited(GIGAPIXELS)
    assert out["chromakey"][0] == "TooLargeError", out
    # before the fix, OpenCV's size assertion escaped from cgvr.ar.video as cv2.error
    assert out["ar"][0] == "TooLargeError", out
    assert "OpenCV cannot decode" in out["ar"][1]


@pytest.mark.parametrize("path,magic", [(HUGE_IDAT, b"\x89PNG"), (GIGAPIXELS, b"BM")])
def test_regression_inputs_are_kept_for_the_fuzzer(path: Path, magic: bytes) -> None:
    assert path.is_file() and path.read_bytes().startswith(magic)
