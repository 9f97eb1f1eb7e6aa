"""Any level beyond the maximum is a clear exit-2 message, however huge (a face count like
4·4^100000 has more digits than Python will print: it used to end in "internal failure")."""

from __future__ import annotations

import re
import sys

import pytest

from cgvr.core.errors import InputError, TooLargeError
from cgvr.planet.params import MAX_LEVELS, check_params


@pytest.mark.parametrize("levels", [100_000, 448_247])
def test_power_of_ten_matches_the_exact_count(levels: int) -> None:
    with pytest.raises(TooLargeError) as err:
        check_params(levels, 0.5, 0.5, 0, "tetra")
    m = re.search(r"about (\d\.\d\d)·10\^([\d,]+) faces", str(err.value))
    mantissa, exponent = float(m[1]), int(m[2].replace(",", ""))
    old = sys.get_int_max_str_digits()
    sys.set_int_max_str_digits(0)  # the reference: the exact integer, printed in full
    try:
        text = str(4 * 4**levels)
    finally:
        sys.set_int_max_str_digits(old)
    assert exponent == len(text) - 1
    assert abs(mantissa - float(text[0] + "." + text[1:4])) <= 0.011


@pytest.mark.parametrize(
    "levels", [MAX_LEVELS + 1, 41, 10**20, 10**5000], ids=["max+1", "41", "1e20", "1e5000"]
)
def test_huge_levels_refused_with_a_message(levels: int) -> None:
    with pytest.raises(TooLargeError, match=rf"supported maximum {MAX_LEVELS}.*use {MAX_LEVELS}"):
        check_params(levels, 0.5, 0.5, 0, "icosa")


def test_hugely_negative_levels() -> None:
    with pytest.raises(InputError, match=r"at least 1.*negative number of about 5,001 digits"):
        check_params(-(10**5000), 0.5, 0.5, 0, "tetra")


@pytest.mark.parametrize(
    "levels", ["100000", "448247", "9" * 4000], ids=["1e5", "448247", "9x4000"]
)
def test_cli_exit_2(levels: str, tmp_path, capsys) -> None:
    from cgvr.cli import main

    out = tmp_path / "x.glb"
    try:
        code = main(["planet", "build", "--levels", levels, "-o", str(out)])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert "beyond the supported maximum" in err
    assert "internal" not in err and "Traceback" not in err
    assert not out.exists()
