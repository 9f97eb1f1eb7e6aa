"""Helpers the test folders share (imported by name: ``tests/`` is on ``sys.path`` because the
root ``conftest.py`` lives here and tests have no packages): running the CLI in-process, loading
a repository script (a benchmark, a tool) as a module, and opening a page in a browser tab
that records its console errors."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

#: The repository's root folder.
ROOT = Path(__file__).resolve().parents[1]

#: The keys of a benchmark row (the `--json` form every benchmark prints).
BENCH_KEYS = frozenset({"figure", "unit", "ours", "anchor", "anchor_value", "ratio"})


def run_cli(capsys: Any, *args: str | Path) -> subprocess.CompletedProcess[str]:
    """``cgvr ARGS...`` in this process (``cgvr.cli.main``), as a finished process: exit code,
    stdout and stderr (``capsys``: pytest's fixture, emptied first)."""
    from cgvr.cli import main

    capsys.readouterr()
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return subprocess.CompletedProcess(args, code, out.out, out.err)


def one_error(out: subprocess.CompletedProcess[str]) -> str:
    """The one ``error: …`` line of a command refused as bad input (exit 2, no traceback)."""
    assert out.returncode == 2, (out.returncode, out.stderr)
    errors = [ln for ln in out.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "Traceback" not in out.stderr, out.stderr
    return errors[0]


def load_script(path: str | Path, name: str | None = None, *, register: bool = False) -> ModuleType:
    """The repository script ``path`` (relative to :data:`ROOT`: ``benchmarks/face.py``,
    ``tools/build_avatar.py``) run as a module named ``name`` (default: ``cgvr_script_<stem>``,
    so it shadows nothing); ``register`` puts it in ``sys.modules`` first (what dataclasses and
    pickling of its objects need)."""
    file = ROOT / path
    spec = importlib.util.spec_from_file_location(name or f"cgvr_script_{file.stem}", file)
    assert spec is not None and spec.loader is not None, file
    module = importlib.util.module_from_spec(spec)
    if register:
        sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def open_tab(
    browser: Any, url: str, *, width: int = 1200, height: int = 900, timeout_ms: float = 60_000
) -> tuple[Any, list[str]]:
    """A new tab (its own context, ``width`` x ``height``) of a Playwright ``browser`` opened at
    ``url`` (until the network is idle), and the list its console errors and uncaught page
    errors go into, for the test to assert empty."""
    context = browser.new_context(viewport={"width": width, "height": height})
    page = context.new_page()
    page.set_default_timeout(timeout_ms)
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
    page.goto(url, wait_until="networkidle")
    return page, errors


def refuse_bad_wav(tab: Any, file_input: str, form: str, error_box: str, endpoint: str) -> None:
    """On a studio page (``tab``: the ``studio_tab`` fixture) upload a file that says it is a
    WAV but is not: the page shows the studio's message naming the format in ``error_box``,
    the only failed request is the 415 of ``endpoint``; the expected 415 is then forgotten so
    the rest of the test starts clean."""
    from playwright.sync_api import expect

    page = tab.page
    page.set_input_files(
        file_input, files=[{"name": "talk.wav", "mimeType": "audio/wav", "buffer": b"hello"}]
    )
    page.locator(f"{form} button[type=submit]").click()
    expect(page.locator(error_box)).to_contain_text("WAV")
    assert tab.failed_requests == [f"{tab.base_url}{endpoint}: 415"], tab.failed_requests
    tab.failed_requests.clear()
    tab.console_errors[:] = [e for e in tab.console_errors if "415" not in e]
