"""The "BodySpeech" page in chromium: generate, play in sync with the audio, profiles, tabs.

Takes the README's screenshots; with CGVR_UPDATE_SCREENSHOTS=1 it saves them under
docs/images/bodyspeech-*.png (otherwise under the test's temporary folder, so a test run leaves
the checkout as it was).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from playwright.sync_api import expect

DOCS = (
    Path(__file__).resolve().parents[2] / "docs" / "images"
    if os.environ.get("CGVR_UPDATE_SCREENSHOTS") == "1"
    else Path(tempfile.mkdtemp(prefix="cgvr-screenshots-"))
)
BODY = {"sample": True, "gesture_emphasis": 0.3, "face_emphasis": 0.2, "seed": 3}


def _matrices(rows: list) -> np.ndarray:
    return np.array(rows, dtype=np.float64).reshape(-1, 16)


@pytest.mark.browser
def test_generate_play_and_profiles(
    studio_tab, studio_browser, studio_url, monkeypatch, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("CGVR_BODYSPEECH_PROFILES", str(tmp_path / "profiles"))
    DOCS.mkdir(parents=True, exist_ok=True)
    tab = studio_tab
    page = tab.page
    tab.goto("/bodyspeech/")
    assert page.locator("h1").inner_text() == "BodySpeech"

    # a non-audio upload: one message on the page, the 415 the only failed request
    page.set_input_files("#bs-audio-file", files=[{"name": "talk.wav", "mimeType": "audio/wav",
                                                    "buffer": b"this is text"}])  # fmt: skip
    page.locator("#bs-panel-synth form button[type=submit]").click()
    expect(page.locator("#bs-error")).to_contain_text("WAV")
    assert len(tab.failed_requests) == 1 and "415" in tab.failed_requests[0]
    tab.failed_requests.clear()
    tab.console_errors[:] = [e for e in tab.console_errors if "415" not in e]

    # Synthesis: the sample sentence with the sliders moved
    page.locator("#bs-gesture").fill("0.3")
    page.locator("#bs-face").fill("0.2")
    page.locator("#bs-seed").fill("3")
    page.locator("#bs-generate").click()
    expect(page.locator("#bs-synth-result")).to_be_visible(timeout=150_000)
    expect(page.locator("#bs-view")).to_have_attribute("data-ready", "1", timeout=60_000)
    expect(page.locator("#bs-synth-facts")).to_contain_text("Gestures placed")
    assert (
        page.locator("#bs-plot").evaluate("img => img.decode().then(() => img.naturalWidth)") > 500
    )
    page.locator("#bs-panel-synth").screenshot(path=str(DOCS / "bodyspeech-synthesis.png"))

    # Player: paused → the pose holds; playing → it moves; paused again → it holds
    # (clicks from here on: the software-rendered viewer keeps chromium busy, so do not wait
    # for navigations after them — there are none on this page)
    page.locator("#bs-tab-player").click(no_wait_after=True)
    job = page.evaluate("() => window.bodyspeech.job")
    page.evaluate("() => { const a = document.getElementById('bs-audio'); a.currentTime = 1.5; }")
    page.wait_for_timeout(400)
    p0 = page.evaluate("() => window.bodyspeech.poseNow()")
    page.wait_for_timeout(300)
    p1 = page.evaluate("() => window.bodyspeech.poseNow()")
    assert p0["t"] == p1["t"] and p0["joints"] == p1["joints"]
    # the pose at audio time t is the pose the server computed for t
    server = page.request.get(f"{studio_url}/api/bodyspeech/pose?job={job}&t={p0['t']}").json()
    assert np.abs(_matrices(p0["joints"]) - _matrices(server["matrices"])).max() < 2e-3
    page.locator("#bs-play").click(no_wait_after=True)
    page.wait_for_timeout(700)
    a = page.evaluate("() => window.bodyspeech.poseNow()")
    page.wait_for_timeout(500)
    b = page.evaluate("() => window.bodyspeech.poseNow()")
    assert b["t"] > a["t"] > p0["t"]
    assert np.abs(_matrices(a["joints"]) - _matrices(b["joints"])).max() > 1e-4
    page.locator("#bs-play").click(no_wait_after=True)  # pause
    page.wait_for_timeout(300)
    c = page.evaluate("() => window.bodyspeech.poseNow()")
    page.wait_for_timeout(400)
    d = page.evaluate("() => window.bodyspeech.poseNow()")
    assert c["t"] == d["t"] and c["joints"] == d["joints"]
    page.locator("#bs-skeleton").check(no_wait_after=True)
    page.evaluate("() => { document.getElementById('bs-audio').currentTime = 3.0; }")
    page.wait_for_timeout(400)
    page.locator("#bs-panel-player").screenshot(path=str(DOCS / "bodyspeech-player.png"))
    shot_a = page.locator("#bs-view").screenshot()
    page.evaluate("() => { document.getElementById('bs-audio').currentTime = 5.9; }")
    page.wait_for_timeout(400)
    assert page.locator("#bs-view").screenshot() != shot_a  # the picture follows the audio
    assert page.locator("#bs-downloads a").count() == 6
    assert page.locator("#bs-generations option").count() >= 1

    # New profile: viseme editing with a live mouth, graph generation, save
    page.locator("#bs-tab-new").click(no_wait_after=True)
    mouth = page.locator("#bs-mouth")
    expect(mouth).to_have_attribute("data-seq", "1", timeout=15_000)
    before = mouth.get_attribute("src")
    page.locator("#bs-shape-sliders input[data-shape=jawOpen]").fill("0.95")
    expect(mouth).not_to_have_attribute("src", before or "", timeout=15_000)
    page.locator("#bs-threshold").fill("0.2")
    page.locator("#bs-build").click(no_wait_after=True)
    expect(page.locator("#bs-graph-result")).to_be_visible(timeout=120_000)
    expect(page.locator("#bs-graph-facts")).to_contain_text("Branching factor")
    page.locator("#bs-name").fill("Wide_jaw")
    page.locator("#bs-save").click(no_wait_after=True)
    expect(page.locator("#bs-save-status")).to_contain_text("revision 1")
    expect(page.locator("#bs-current-profile")).to_have_text("Wide_jaw")
    page.locator("#bs-panel-new").screenshot(path=str(DOCS / "bodyspeech-new-profile.png"))

    # Load profile: it is listed and loads back
    page.locator("#bs-tab-load").click(no_wait_after=True)
    expect(page.locator("#bs-profiles option[value=Wide_jaw]")).to_have_count(1)
    page.locator("#bs-profiles").select_option("default")
    page.locator("#bs-load").click(no_wait_after=True)
    expect(page.locator("#bs-current-profile")).to_have_text("default")
    tab.assert_clean()


SHORT = "Gestures follow the voice."


@pytest.mark.browser
def test_ten_simultaneous_generations_from_separate_contexts(studio_browser, studio_url) -> None:  # type: ignore[no-untyped-def]
    """The issue's concurrency check: 10 generations started at once from 10 browser contexts
    (one chromium) all finish, each byte-for-byte the glb of the same request made alone; a
    short recording keeps it within the test budget."""
    import io

    import soundfile as sf

    from cgvr.speech import synthesize

    syn = synthesize(SHORT)
    buf = io.BytesIO()
    sf.write(buf, np.asarray(syn.audio, dtype=np.float32), int(syn.sample_rate), format="WAV")
    script = """async (body) => {
      const r = await fetch('/api/bodyspeech/generate', {method: 'POST',
        headers: {'content-type': 'application/json'}, body: JSON.stringify(body)});
      if (!r.ok) return {error: `${r.status} ${await r.text()}`};
      const {job} = await r.json();
      for (;;) {
        const j = await (await fetch(`/api/jobs/${job}`)).json();
        if (['done', 'failed', 'cancelled'].includes(j.status)) {
          if (j.status !== 'done') return {error: j.error};
          const glb = j.outputs.find((o) => o.name.endsWith('.glb'));
          const bytes = await (await fetch(glb.url)).arrayBuffer();
          const d = await crypto.subtle.digest('SHA-256', bytes);
          const hex = Array.from(new Uint8Array(d), (b) => b.toString(16).padStart(2, '0'));
          return {sha: hex.join(''), size: bytes.byteLength};
        }
        await new Promise((res) => setTimeout(res, 100));
      }
    }"""
    contexts = [studio_browser.new_context() for _ in range(11)]
    try:
        pages = [c.new_page() for c in contexts]
        errors: list[str] = []
        for p in pages:
            p.on("pageerror", lambda e: errors.append(str(e)))
            p.goto(f"{studio_url}/bodyspeech/", wait_until="domcontentloaded")
        up = pages[0].request.post(
            f"{studio_url}/api/bodyspeech/audio",
            multipart={"file": {"name": "short.wav", "mimeType": "audio/wav",
                                "buffer": buf.getvalue()}},
        )  # fmt: skip
        assert up.ok, up.text()
        body = {"upload": up.json()["upload"], "transcript": SHORT, "gesture_emphasis": 0.4,
                "face_emphasis": 0.3, "seed": 7}  # fmt: skip
        alone = pages[0].evaluate(script, body)
        assert "sha" in alone and alone["size"] > 10_000, alone
        # start ten at once (each page keeps its promise), then collect
        for p in pages[1:]:
            p.evaluate(f"(body) => {{ window.__bs = ({script})(body); return true; }}", body)
        results = [p.evaluate("() => window.__bs") for p in pages[1:]]
        assert len(results) == 10
        assert [r.get("sha") for r in results] == [alone["sha"]] * 10, results
        assert not errors, errors
    finally:
        for c in contexts:
            c.close()
