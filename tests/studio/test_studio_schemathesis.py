"""schemathesis against the studio's OpenAPI schema, on a live server: no route answers 5xx, and
every 4xx carries a message ``{"error": "..."}`` a person can act on.

Bounded for the suite (``CGVR_SCHEMA_EXAMPLES`` examples an operation, default 3, no coverage
phase); the longer run documented in SECURITY.md is ``CGVR_SCHEMA_EXAMPLES=100
CGVR_SCHEMA_COVERAGE=1 uv run pytest tests/studio/test_studio_schemathesis.py``. A 503 is
allowed only as the studio's designed "queue full" answer (with its message); anything else at
500 or above fails.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

schemathesis = pytest.importorskip("schemathesis")
from hypothesis import HealthCheck, Phase, settings  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "loadtest"))
from cgvr_loadtest import kill_studio, studio_process  # noqa: E402

EXAMPLES = int(os.environ.get("CGVR_SCHEMA_EXAMPLES", "3"))
COVERAGE = os.environ.get("CGVR_SCHEMA_COVERAGE", "") == "1"


@pytest.fixture(scope="module")
def live_studio(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The studio as its own process (the jobs the run starts do not share this interpreter),
    with saved profiles in a temporary folder, never the user's."""
    profiles = tmp_path_factory.mktemp("profiles")
    proc, url = studio_process(workers=2, env={"CGVR_BODYSPEECH_PROFILES": str(profiles)})
    try:
        yield url
    finally:
        kill_studio(proc)


def _schema():  # type: ignore[no-untyped-def]
    """The schema the studio serves at /api/openapi.json (built from the same app code)."""
    from cgvr.studio import create_app

    loaded = schemathesis.openapi.from_dict(create_app().openapi())
    # The coverage phase (boundary values of every parameter) multiplies the cases ~4x: the
    # long run turns it on.
    loaded.config.phases.coverage.enabled = COVERAGE
    return loaded


schema = _schema()


def _error_text(response) -> str | None:  # type: ignore[no-untyped-def]
    try:
        body = response.json()
    except Exception:
        return None
    if isinstance(body, dict) and isinstance(body.get("error"), str):
        return body["error"].strip() or None
    return None


@schemathesis.check
def no_5xx_and_4xx_has_message(ctx, response, case) -> None:  # type: ignore[no-untyped-def]
    """The studio's contract for every route."""
    status = response.status_code
    message = _error_text(response)
    if status == 503 and message and "busy" in message:
        return None  # the bounded queue doing its job
    if status >= 500:
        raise AssertionError(f"{case.method} {case.formatted_path} answered {status}: {message}")
    if 400 <= status < 500 and not message:
        raise AssertionError(
            f"{case.method} {case.formatted_path} answered {status} without a message: "
            f"{response.text[:200]!r}"
        )
    return None


@schema.parametrize()
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    phases=[Phase.explicit, Phase.generate],
    suppress_health_check=list(HealthCheck),
    derandomize=True,
)
def test_no_route_answers_5xx_or_a_bare_4xx(case, live_studio: str) -> None:  # type: ignore[no-untyped-def]
    case.call_and_validate(base_url=live_studio, checks=[no_5xx_and_4xx_has_message], timeout=60)
