"""The fuzzing harness: Hypothesis draws mutations of real seed files and checks the contract.

Mutations are what breaks parsers in practice: bit flips, bytes inserted or deleted, a chunk
duplicated or dropped, truncation, two seeds spliced, and — for text formats — numbers replaced
by edge values (0, -1, huge, nan, 1e309), brackets and keywords repeated or removed. Each case is
written to a temporary file and read with a per-case time-out (SIGALRM) under the target's
reader. A case breaks the contract when anything but ``InputError`` escapes (``RecursionError``
and ``MemoryError`` included) or the time-out fires; it is saved under ``fuzz/crashes/<target>/``
and, once fixed, moved to ``fuzz/regressions/<target>/`` where every run replays it.
"""

from __future__ import annotations

import contextlib
import hashlib
import re
import signal
import tempfile
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import seed as hypothesis_seed
from hypothesis import strategies as st
from targets import Target

from cgvr.core.errors import InputError

HERE = Path(__file__).resolve().parent
CRASHES = HERE / "crashes"
REGRESSIONS = HERE / "regressions"
EDGE_NUMBERS = [b"0", b"-1", b"1e309", b"nan", b"-inf", b"99999999999999999999", b"", b"0.0",
                b"-0", b"4294967296", b"1e-320", b"3.5.2"]  # fmt: skip
TEXT_TOKENS = [b"{", b"}", b"[", b"]", b"<", b">", b'"', b"\n", b"=", b",", b"ROOT", b"JOINT",
               b"End Site", b"MOTION", b"Frames:", b"<node>", b"</node>", b"\x00", b"\xff\xfe",
               b"<!DOCTYPE x [<!ENTITY a 'aaaa'>]>", b"&a;", b"'", b"\\", b"\t"]  # fmt: skip
_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


class ContractBroken(AssertionError):
    """A case made the reader raise something other than InputError, or hang."""


class _Timeout(BaseException):
    pass


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise inside the block once ``seconds`` have passed (main thread, POSIX)."""

    def fire(signum: int, frame: object) -> None:
        # Re-arm first: an exception raised while the interpreter runs a gc callback is
        # printed and dropped ("Exception ignored in ..."), so the alarm must ring again.
        signal.setitimer(signal.ITIMER_REAL, 0.25)
        raise _Timeout

    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@st.composite
def mutated(draw: st.DrawFn, seeds: list[bytes], text: bool) -> bytes:
    data = bytearray(draw(st.sampled_from(seeds)))
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(
            ["flip", "insert", "delete", "duplicate", "truncate", "splice", "byte"]
            + (["number", "token", "line"] * 2 if text else [])
        ))  # fmt: skip
        n = len(data)
        at = draw(st.integers(0, max(n - 1, 0)))
        if op == "flip" and n:
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif op == "byte" and n:
            data[at] = draw(st.integers(0, 255))
        elif op == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif op == "delete" and n:
            del data[at : at + draw(st.integers(1, 64))]
        elif op == "duplicate" and n:
            size = draw(st.integers(1, 256))
            data[at:at] = data[at : at + size] * draw(st.integers(1, 8))
        elif op == "truncate":
            del data[at:]
        elif op == "splice":
            other = draw(st.sampled_from(seeds))
            cut = draw(st.integers(0, len(other)))
            data = data[:at] + bytearray(other[cut:])
        elif op == "number":
            nums = list(_NUMBER.finditer(bytes(data)))
            if nums:
                m = draw(st.sampled_from(nums))
                data[m.start() : m.end()] = draw(st.sampled_from(EDGE_NUMBERS))
        elif op == "token":
            data[at:at] = draw(st.sampled_from(TEXT_TOKENS))
        elif op == "line" and n:
            lines = bytes(data).split(b"\n")
            k = draw(st.integers(0, len(lines) - 1))
            how = draw(st.sampled_from(["drop", "repeat", "swap"]))
            if how == "drop":
                del lines[k]
            elif how == "repeat":
                lines[k:k] = [lines[k]] * draw(st.integers(1, 50))
            else:
                j = draw(st.integers(0, len(lines) - 1))
                lines[k], lines[j] = lines[j], lines[k]
            data = bytearray(b"\n".join(lines))
    return bytes(data)


def check_case(target: Target, data: bytes, folder: Path, timeout: float) -> str | None:
    """Read ``data`` as ``target``; None when the contract holds, else what broke it."""
    path = folder / f"case{target.suffix}"
    path.write_bytes(data)
    try:
        with time_limit(timeout):
            target.read(path)
    except InputError as exc:
        if not str(exc).strip():
            return "InputError without a message"
        return None
    except _Timeout:
        return f"no answer within {timeout:g} s (a hang)"
    except (Exception, RecursionError, MemoryError) as exc:  # the contract: nothing else escapes
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
        return f"{type(exc).__name__}: {str(exc)[:200]}{where}"
    finally:
        for p in folder.iterdir():
            if p.is_file():
                p.unlink()
    return None


def save_crash(target: Target, data: bytes, why: str) -> Path:
    folder = CRASHES / target.name
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / (hashlib.sha256(data).hexdigest()[:16] + target.suffix)
    path.write_bytes(data)
    path.with_name(path.name + ".txt").write_text(why + "\n")
    return path


@dataclass
class TargetResult:
    name: str
    cases: int = 0
    seeds: int = 0
    regressions: int = 0
    seconds: float = 0.0
    crashes: list[str] = field(default_factory=list)


def replay_regressions(target: Target, timeout: float) -> tuple[int, list[str]]:
    """Every kept crashing input of ``target`` again: each must now keep the contract."""
    folder = REGRESSIONS / target.name
    cases = sorted(p for p in folder.glob(f"*{target.suffix}")) if folder.is_dir() else []
    broken = []
    with tempfile.TemporaryDirectory() as d:
        for p in cases:
            why = check_case(target, p.read_bytes(), Path(d), timeout)
            if why:
                broken.append(f"{p.name}: {why}")
    return len(cases), broken


def fuzz_target(
    target: Target, cases: int, *, seed: int = 0, timeout: float = 5.0, shrink: bool = False
) -> TargetResult:
    """Run ``cases`` mutated inputs through ``target`` (deterministic for a seed)."""
    seeds = [s for s in target.seeds() if s]
    result = TargetResult(target.name, seeds=len(seeds))
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:  # imports and first-call set-up, untimed
        check_case(target, seeds[0], Path(d), timeout=600.0)
    result.regressions, broken = replay_regressions(target, timeout)
    result.crashes += broken
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        found: list[tuple[bytes, str]] = []

        @hypothesis_seed(seed)
        @settings(
            max_examples=cases,
            deadline=None,
            database=None,
            derandomize=False,
            phases=[Phase.generate, *([Phase.shrink] if shrink else [])],
            suppress_health_check=list(HealthCheck),
            report_multiple_bugs=False,
        )
        @given(mutated(seeds, target.text))
        def case(data: bytes) -> None:
            result.cases += 1
            why = check_case(target, data, folder, timeout)
            if why:
                found.append((data, why))
                raise ContractBroken(why)

        try:
            case()
        except ContractBroken:
            data, why = found[-1]
            path = save_crash(target, data, why)
            result.crashes.append(f"{why} (input kept in {path.relative_to(HERE.parent)})")
    result.seconds = time.perf_counter() - t0
    return result


__all__ = ["TargetResult", "check_case", "fuzz_target", "mutated", "replay_regressions"]
