"""The "Speech" page in a real browser: sample analysis, sliders, bad upload."""

from __future__ import annotations

import pytest
from playwright.sync_api import expect

from cgvr_testing import refuse_bad_wav

pytestmark = pytest.mark.browser


def test_speech_page_analyzes_the_sample_and_sliders_update(studio_tab, tmp_path) -> None:
    studio_tab.goto("/speech/")
    page = studio_tab.page
    assert page.locator("h1").inner_text() == "Speech"
    # a bad upload is refused with a message on the page
    refuse_bad_wav(
        studio_tab, "#speech-file", "#speech-input form", "#speech-error", "/api/speech/upload"
    )

    page.locator("#speech-sample").click()
    rows = page.locator("#speech-accents tbody tr")
    expect(page.locator("#speech-result")).to_be_visible(timeout=90_000)
    expect(rows.first).to_be_visible()
    before = rows.count()
    assert before >= 3
    first_word = rows.first.locator("td").nth(3).inner_text()
    assert first_word not in {"", "–"}
    # the strength threshold slider to its maximum: only the strongest accent remains
    page.locator("#thr").focus()
    page.keyboard.press("End")
    expect(page.locator("#thr-value")).to_have_text("1.00")
    expect(page.locator("#speech-accents")).to_have_attribute("data-count", "1")
    assert rows.count() == 1 and rows.first.locator("td").nth(2).inner_text() == "1.00"
    # back down: more accents again
    page.keyboard.press("Home")
    expect(page.locator("#thr-value")).to_have_text("0.00")
    expect(page.locator("#speech-accents")).not_to_have_attribute("data-count", "1")
    assert rows.count() > before
    # the plot is drawn (non-blank canvas) and the downloads are offered
    box = page.locator("#speech-plot").bounding_box()
    assert box and box["height"] > 300
    page.locator("#speech-plot").screenshot(path=str(tmp_path / "plot.png"))
    assert (tmp_path / "plot.png").stat().st_size > 10_000
    assert page.locator("#speech-downloads a").count() >= 4
    studio_tab.assert_clean()
