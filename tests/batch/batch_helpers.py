"""Helpers shared by the batch test modules (imported by name: tests have no packages)."""

from __future__ import annotations

import signal
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any

from cgvr.batch import JOURNAL_NAME, run_batch


def journal_rows(out: Path, sql: str, params: tuple = ()) -> list[tuple] | None:
    """The rows ``sql`` selects from the journal of a batch in ``out`` that may still be
    creating it: None while there is no journal yet or it cannot be read at this moment."""
    if not (out / JOURNAL_NAME).exists():
        return None
    try:
        con = sqlite3.connect(out / JOURNAL_NAME, timeout=10)
        try:
            return con.execute(sql, params).fetchall()
        finally:
            con.close()
    except sqlite3.OperationalError:
        return None


def journal_row(out: Path, sql: str, params: tuple = ()) -> tuple | None:
    """The first row of :func:`journal_rows` (None: no journal yet, or no such row)."""
    rows = journal_rows(out, sql, params)
    return rows[0] if rows else None


def ctrl_c_as_in_a_terminal() -> None:
    """The batch gets SIGINT's default disposition, as a command typed in a terminal has: a
    suite started in the background (`cmd &`) hands its children SIGINT ignored, and a process
    that starts with it ignored rightly ignores Ctrl-C (a ``preexec_fn`` for ``Popen``)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def running_pid(out: Path, key: str) -> int | None:
    """The worker pid of item ``key`` while the journal says it is running (else None)."""
    row = journal_row(out, "SELECT pid FROM items WHERE key = ? AND state = 'running'", (key,))
    return row[0] if row else None


def batch_in_thread(*args: Any, **kwargs: Any) -> tuple[threading.Thread, dict[str, Any]]:
    """``run_batch(*args, **kwargs)`` started in a thread; the dict gets its report (``"rep"``)
    or the exception it raised (``"error"``) once it ends."""
    result: dict[str, Any] = {}

    def run() -> None:
        try:
            result["rep"] = run_batch(*args, **kwargs)
        except BaseException as exc:  # pragma: no cover - shown by the caller's assert
            result["error"] = exc

    t = threading.Thread(target=run)
    t.start()
    return t, result


def wait_running_pid(
    out: Path, key: str, thread: threading.Thread, *, seconds: float, poll: float
) -> int | None:
    """Poll (every ``poll`` s, for at most ``seconds``, while the batch ``thread`` lives) for
    the pid of item ``key`` once it runs; None if it never did."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and thread.is_alive():
        time.sleep(poll)
        pid = running_pid(out, key)
        if pid is not None:
            return pid
    return None
