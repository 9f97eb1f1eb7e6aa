"""The batch journal carries a format version: a journal a newer cgvr wrote is refused with a
message saying so (or started afresh with --force), never misread."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from cgvr.batch.journal import JOURNAL_NAME, SCHEMA_VERSION, Journal
from cgvr.core.errors import InputError


def test_a_journal_from_a_newer_format_is_refused_unless_forced(tmp_path: Path) -> None:
    Journal.open(tmp_path, "accents").close()
    with sqlite3.connect(tmp_path / JOURNAL_NAME) as con:
        con.execute("UPDATE meta SET value = ? WHERE key = 'version'", (str(SCHEMA_VERSION + 1),))
    with pytest.raises(InputError, match=f"format version {SCHEMA_VERSION + 1}.*upgrade cgvr"):
        Journal.open(tmp_path, "accents")
    j = Journal.open(tmp_path, "accents", force=True)
    assert j.meta()["version"] == str(SCHEMA_VERSION) and j.meta()["job"] == "accents"
    j.close()
    Journal.open(tmp_path, "accents").close()  # the current version opens as before
