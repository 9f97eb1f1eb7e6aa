"""The batch journal: one SQLite database (WAL mode) in OUTDIR that records every item.

Each item's row holds its input path and content hash, the hash of its parameters, its state
(``pending``, ``running``, ``done``, ``failed``), attempts, the error message, its output files
with their hashes, and timings. An item is marked ``done`` only after its outputs are in place
(moved in atomically), so a crash at any moment leaves at worst a ``running`` row, which the next
run treats as not done. Writers in several processes are safe (SQLite locking, busy timeout).
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cgvr.core.errors import InputError

JOURNAL_NAME = "cgvr-batch.sqlite"
SCHEMA_VERSION = 1
STATES = ("pending", "running", "done", "failed")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS items (
    key TEXT PRIMARY KEY,
    input TEXT NOT NULL,
    input_hash TEXT NOT NULL,
    params TEXT NOT NULL,
    params_hash TEXT NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('pending', 'running', 'done', 'failed')),
    attempts INTEGER NOT NULL DEFAULT 0,
    error TEXT,
    outputs TEXT NOT NULL DEFAULT '[]',
    pid INTEGER,
    worker TEXT,
    started REAL,
    finished REAL,
    seconds REAL,
    updated REAL NOT NULL
);
"""


@dataclass(frozen=True)
class ItemRecord:
    """One row of the journal."""

    key: str
    input: str
    input_hash: str
    params: dict[str, Any]
    params_hash: str
    state: str
    attempts: int
    error: str | None
    outputs: list[dict[str, Any]]
    pid: int | None
    worker: str | None
    started: float | None
    finished: float | None
    seconds: float | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "input": self.input,
            "input_hash": self.input_hash,
            "params_hash": self.params_hash,
            "state": self.state,
            "attempts": self.attempts,
            "error": self.error,
            "outputs": self.outputs,
            "seconds": self.seconds,
        }


def _connect(path: Path, timeout: float = 30.0) -> sqlite3.Connection:
    con = sqlite3.connect(str(path), timeout=timeout, isolation_level=None)
    con.execute(f"PRAGMA busy_timeout = {int(timeout * 1000)}")
    return con


class Journal:
    """The journal of one OUTDIR (see the module docstring)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._con = _connect(path)
        self._con.execute("PRAGMA journal_mode = WAL")
        self._con.execute("PRAGMA synchronous = NORMAL")

    # -- opening ------------------------------------------------------------------------------

    @classmethod
    def open(cls, outdir: Path, job: str, *, force: bool = False) -> Journal:
        """The journal in ``outdir`` (created); refuses one that belongs to another job unless
        ``force`` (which starts it afresh)."""
        outdir.mkdir(parents=True, exist_ok=True)
        path = outdir / JOURNAL_NAME
        try:
            j = cls(path)
            j._con.executescript(_SCHEMA)
            meta = j.meta()
        except sqlite3.DatabaseError as exc:
            raise InputError(
                f"{path}: not a readable batch journal ({exc}); choose another OUTDIR"
            ) from None
        found = meta.get("job")
        version = meta.get("version", str(SCHEMA_VERSION))
        if found is not None and version != str(SCHEMA_VERSION) and not force:
            j.close()
            raise InputError(
                f"{path} is a batch journal of format version {version} (this cgvr reads "
                f"version {SCHEMA_VERSION}): a newer cgvr wrote it; upgrade cgvr, or pass --force "
                "to start this batch afresh there"
            )
        if found is not None and (found != job or version != str(SCHEMA_VERSION)):
            if not force:
                j.close()
                raise InputError(
                    f"{outdir} holds the journal of a {found!r} batch, not {job!r}; "
                    "choose another OUTDIR, or pass --force to start this one afresh there"
                )
            with j._tx() as con:
                con.execute("DELETE FROM items")
                con.execute("DELETE FROM meta")
            found = None
        if found is None:
            with j._tx() as con:
                con.executemany(
                    "INSERT OR REPLACE INTO meta VALUES (?, ?)",
                    [("job", job), ("version", str(SCHEMA_VERSION)), ("created", str(time.time()))],
                )
        return j

    @classmethod
    def read(cls, outdir: Path) -> Journal | None:
        """The journal in ``outdir`` if there is one (for dry runs and reports)."""
        path = outdir / JOURNAL_NAME
        if not path.is_file():
            return None
        return cls(path)

    def close(self) -> None:
        self._con.close()

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        self._con.execute("BEGIN IMMEDIATE")
        try:
            yield self._con
        except BaseException:
            self._con.execute("ROLLBACK")
            raise
        self._con.execute("COMMIT")

    # -- reading ------------------------------------------------------------------------------

    def meta(self) -> dict[str, str]:
        return dict(self._con.execute("SELECT key, value FROM meta").fetchall())

    def get(self, key: str) -> ItemRecord | None:
        row = self._con.execute("SELECT * FROM items WHERE key = ?", (key,)).fetchone()
        return _record(row) if row else None

    def records(self) -> list[ItemRecord]:
        return [_record(r) for r in self._con.execute("SELECT * FROM items ORDER BY key")]

    def counts(self) -> dict[str, int]:
        out = dict.fromkeys(STATES, 0)
        out.update(self._con.execute("SELECT state, COUNT(*) FROM items GROUP BY state").fetchall())
        return out

    # -- writing ------------------------------------------------------------------------------

    def upsert_pending(
        self,
        key: str,
        input_path: str,
        input_hash: str,
        params: dict[str, Any],
        params_hash: str,
        *,
        reset_attempts: bool = False,
    ) -> None:
        """Queue an item: new or changed (attempts reset), unfinished (attempts kept), or
        failed and retried on request (``reset_attempts``)."""
        now = time.time()
        with self._tx() as con:
            row = con.execute(
                "SELECT input_hash, params_hash FROM items WHERE key = ?", (key,)
            ).fetchone()
            if row is None or tuple(row) != (input_hash, params_hash):
                con.execute(
                    "INSERT OR REPLACE INTO items (key, input, input_hash, params, params_hash,"
                    " state, attempts, error, outputs, updated) VALUES (?, ?, ?, ?, ?, 'pending',"
                    " 0, NULL, '[]', ?)",
                    (key, input_path, input_hash, json.dumps(params), params_hash, now),
                )
            else:
                con.execute(
                    "UPDATE items SET state = 'pending', input = ?, updated = ?,"
                    " attempts = CASE WHEN ? THEN 0 ELSE attempts END WHERE key = ?",
                    (input_path, now, int(reset_attempts), key),
                )

    def mark_running(self, key: str, worker: str) -> None:
        with self._tx() as con:
            con.execute(
                "UPDATE items SET state = 'running', worker = ?, started = ?, pid = NULL,"
                " updated = ? WHERE key = ?",
                (worker, time.time(), time.time(), key),
            )

    def mark_done(self, key: str, outputs: list[dict[str, Any]], seconds: float) -> None:
        now = time.time()
        with self._tx() as con:
            con.execute(
                "UPDATE items SET state = 'done', attempts = attempts + 1, error = NULL,"
                " outputs = ?, finished = ?, seconds = ?, updated = ? WHERE key = ?",
                (json.dumps(outputs), now, seconds, now, key),
            )

    def mark_failed(self, key: str, error: str, *, final: bool, seconds: float | None) -> int:
        """Record a failed attempt; ``final`` marks the item failed, else pending again.
        Returns the attempts made so far."""
        now = time.time()
        with self._tx() as con:
            con.execute(
                "UPDATE items SET state = ?, attempts = attempts + 1, error = ?, finished = ?,"
                " seconds = ?, updated = ? WHERE key = ?",
                ("failed" if final else "pending", error, now, seconds, now, key),
            )
            row = con.execute("SELECT attempts FROM items WHERE key = ?", (key,)).fetchone()
        return int(row[0])

    def mark_interrupted(self, key: str) -> None:
        """Back to pending without costing an attempt (Ctrl-C, or a pool lost to another item)."""
        with self._tx() as con:
            con.execute(
                "UPDATE items SET state = 'pending', pid = NULL, updated = ? WHERE key = ?"
                " AND state = 'running'",
                (time.time(), key),
            )

    def release_running(self, keys: list[str]) -> int:
        """Every one of ``keys`` still marked running back to pending, in one transaction: what
        the driver does once no worker runs anything (a Ctrl-C that came between marking an item
        running and handing it over leaves no row "running"). Returns how many rows changed."""
        with self._tx() as con:
            cur = con.executemany(
                "UPDATE items SET state = 'pending', pid = NULL, updated = ? WHERE key = ?"
                " AND state = 'running'",
                [(time.time(), k) for k in keys],
            )
            return cur.rowcount


def record_pid(journal_path: str, key: str, pid: int) -> None:
    """Called by a worker when it starts an item (so a crash can be traced to its item)."""
    try:
        con = _connect(Path(journal_path), timeout=10.0)
        try:
            con.execute("UPDATE items SET pid = ? WHERE key = ?", (pid, key))
        finally:
            con.close()
    except sqlite3.Error:
        pass  # a worker on another machine has no access to the journal: nothing to record


def _record(row: tuple[Any, ...]) -> ItemRecord:
    (key, inp, ih, params, ph, state, attempts, error, outputs, pid, worker, started, finished,
     seconds, _updated) = row  # fmt: skip
    return ItemRecord(
        key, inp, ih, json.loads(params), ph, state, int(attempts), error, json.loads(outputs),
        pid, worker, started, finished, seconds,
    )  # fmt: skip


__all__ = ["JOURNAL_NAME", "ItemRecord", "Journal", "record_pid"]
