"""The "ECS inspector" page in Debian's chromium: a live world, then its saved frames; and a
bad key script shown to the user."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

pytestmark = pytest.mark.browser


def wait_until(page, predicate: str, timeout: float = 20.0) -> None:
    """Poll a JS arrow function (wait_for_function's strings would break the page's CSP)."""
    deadline = time.monotonic() + timeout
    while not page.evaluate(predicate):
        if time.monotonic() > deadline:
            raise AssertionError(f"still false after {timeout} s: {predicate}")
        page.wait_for_timeout(100)


def test_live_world_inspector(studio_tab, tmp_path: Path) -> None:
    studio_tab.goto("/")
    page = studio_tab.page
    link = page.locator('#pages a[href="/ecs/"]')
    assert link.count() == 1
    link.click()
    page.wait_for_load_state("networkidle")
    assert page.locator("h1").inner_text() == "ECS inspector"
    page.fill("#frames", "150")
    page.fill("#seed", "4")
    page.click("#start")
    # live: archetype rows, the systems in manager order, the latest frame
    page.wait_for_selector("#archetypes tbody tr")
    wait_until(
        page,
        "() => document.querySelector('#live-frame').complete && "
        "document.querySelector('#live-frame').naturalWidth === 800",
    )
    systems = page.locator("#systems tbody tr")
    assert systems.count() == 12
    assert systems.first.get_attribute("data-system") == "ControlSystem"
    assert systems.last.get_attribute("data-system") == "DrawSystem"
    alien_row = page.locator("#archetypes tbody tr[data-components*='Alien']")
    assert alien_row.count() >= 1
    assert "Alien" in alien_row.first.inner_text()
    # the ship's pilot component lives in a sparse set, not in the ship's archetype
    sparse = {
        r.get_attribute("data-component"): int(r.locator("td").first.inner_text())
        for r in page.locator("#sparse tbody tr").all()
    }
    assert sparse.get("UserMove", 0) + sparse.get("AIMove", 0) == 1  # one ship, one pilot
    assert page.locator("#archetypes tbody tr[data-components*='UserMove']").count() == 0
    # done: the saved frames, loaded
    page.wait_for_selector("#frames-panel:not([hidden]) #gallery img")
    wait_until(
        page,
        "() => [...document.querySelectorAll('#gallery img')]"
        ".every((i) => i.complete && i.naturalWidth)",
    )
    assert page.locator("#gallery img").count() == 4
    facts = page.locator("#game-facts").inner_text()
    assert "150 / 150" in facts and "the computer" in facts
    page.screenshot(path=str(tmp_path / "ecs.png"), full_page=True)
    studio_tab.assert_clean()


def test_bad_key_script_is_shown(studio_tab) -> None:
    studio_tab.goto("/ecs/")
    page = studio_tab.page
    page.select_option("#pilot", "script")
    assert page.locator("#script-box").is_visible()
    page.click("#check-script")
    wait_until(page, "() => document.querySelector('#script-summary').textContent.length > 0")
    assert "entries up to frame 360" in page.locator("#script-summary").inner_text()
    page.fill("#script", '[{"frame": 0, "keys": ["jump"]}]')
    page.click("#check-script")
    error = page.locator("#kit-error")
    error.wait_for(state="visible")
    assert "unknown key(s) ['jump']" in error.inner_text()
    page.fill("#script", "")
    page.click("#start")
    wait_until(
        page, "() => document.querySelector('#kit-error').textContent.includes('script is empty')"
    )
    # the only failures are the two refused requests, which the page explained
    assert all("400" in f for f in studio_tab.failed_requests), studio_tab.failed_requests
    assert len(studio_tab.failed_requests) == 2
    assert all("status of 400" in c for c in studio_tab.console_errors), studio_tab.console_errors
