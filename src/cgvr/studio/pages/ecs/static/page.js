// "ECS inspector": start a headless Alien Invasion world, follow it live over server-sent
// events (archetypes, systems' time per tick, the latest frame), then show saved frames.
import { clearError, downloadLink, el, facts, mountLayout, postJSON, runJob, showError } from "/static/kit/kit.js";

mountLayout("ECS inspector");
const $ = (id) => document.getElementById(id);
const MAX_SCRIPT_BYTES = 1_000_000;

let source = null;

function chips(archetype) {
  const columnar = new Set(archetype.columnar);
  return archetype.components.map((name) =>
    el("span", { class: columnar.has(name) ? "ecs-chip ecs-columnar" : "ecs-chip" }, name));
}

function render(job, snap) {
  const g = snap.game;
  $("game-facts").replaceChildren(...facts([
    ["Tick", `${snap.frame} / ${snap.frames}`],
    ["Entities", snap.entities],
    ["Archetypes", `${snap.archetypes.length} in use (${snap.archetype_count} seen)`],
    ["Score", g.score],
    ["Lives", g.lives],
    ["Aliens destroyed", g.aliens_destroyed],
    ["Wave", g.wave],
    ["Pilot", g.pilot === "ai" ? "the computer (AIMove)" : "keys (UserMove)"],
    ["Game over", g.game_over ? "yes" : "no"],
  ]).childNodes);
  $("archetypes").tBodies[0].replaceChildren(...snap.archetypes.map((a) =>
    el("tr", { dataset: { components: a.components.join("+") } },
      el("td", {}, a.entities), el("td", {}, chips(a)))));
  $("sparse").tBodies[0].replaceChildren(...(snap.sparse || []).map((s) =>
    el("tr", { dataset: { component: s.component } },
      el("td", {}, s.entities), el("td", {}, el("span", { class: "ecs-chip" }, s.component)))));
  const total = snap.systems.reduce((s, x) => s + x.ms, 0) || 1;
  $("systems").tBodies[0].replaceChildren(...snap.systems.map((s) =>
    el("tr", { dataset: { system: s.name } },
      el("td", {}, s.priority), el("td", {}, s.name), el("td", {}, s.ms.toFixed(3)),
      el("td", {}, el("meter", { min: "0", max: "1", value: String(s.ms / total),
        "aria-label": `${s.name}: ${((100 * s.ms) / total).toFixed(0)}% of the tick` })))));
  if (snap.has_frame && $("live-frame").dataset.seq !== String(snap.frame_seq)) {
    wanted = { job, seq: snap.frame_seq };
    if (!frameBusy) nextFrame();
  }
}

// One frame request at a time: a newer frame waits until the current one has loaded (changing
// src mid-load would abort a request).
let wanted = null;
let frameBusy = false;

function nextFrame() {
  if (!wanted) {
    frameBusy = false;
    return;
  }
  const { job, seq } = wanted;
  wanted = null;
  frameBusy = true;
  const img = $("live-frame");
  img.dataset.seq = String(seq);
  img.src = `/api/ecs/live/${encodeURIComponent(job)}/frame.png?seq=${seq}`;
  $("frame-caption").textContent = `tick ${seq}`;
}

$("live-frame").addEventListener("load", nextFrame);
$("live-frame").addEventListener("error", nextFrame);

function follow(job) {
  source?.close();
  $("live").hidden = false;
  const es = new EventSource(`/api/ecs/live/${encodeURIComponent(job)}/events`);
  source = es;
  let ended = false;
  let closer = 0;
  es.addEventListener("snapshot", (e) => render(job, JSON.parse(e.data)));
  // The server ends the stream right after "end": close once it has (the "error" that
  // follows), not at once, so no request still in flight is aborted.
  es.addEventListener("end", () => {
    ended = true;
    closer = setTimeout(() => es.close(), 2000);
  });
  es.addEventListener("error", () => {
    if (!ended) return; // a dropped stream: EventSource reconnects by itself
    clearTimeout(closer);
    es.close();
  });
}

function showFrames(done) {
  const outputs = done.outputs ?? [];
  if (!outputs.length) return;
  $("gallery").replaceChildren(...outputs.map((o) =>
    el("figure", {},
      el("img", { src: o.url, alt: `frame ${o.name}`, width: "800", height: "600" }),
      el("figcaption", {}, downloadLink(o, o.name)))));
  $("frames-panel").hidden = false;
}

function requestBody() {
  const pilot = $("pilot").value;
  return {
    seed: Number($("seed").value),
    frames: Number($("frames").value),
    lives: Number($("lives").value),
    fire_rate: Number($("fire-rate").value),
    pilot,
    script: pilot === "script" ? $("script").value : null,
    realtime: $("realtime").checked,
  };
}

$("pilot").addEventListener("change", () => {
  $("script-box").hidden = $("pilot").value !== "script";
});

$("script-file").addEventListener("change", async () => {
  const file = $("script-file").files?.[0];
  if (!file) return;
  clearError();
  if (file.size > MAX_SCRIPT_BYTES) {
    showError(`'${file.name}' is larger than 1 MB; a key script is a short JSON list`);
    return;
  }
  $("script").value = await file.text();
  $("script-summary").textContent = `read ${file.name}`;
});

$("check-script").addEventListener("click", async () => {
  clearError();
  $("script-summary").textContent = "";
  try {
    const r = await postJSON("/api/ecs/script", { text: $("script").value });
    $("script-summary").textContent =
      `${r.entries} entries up to frame ${r.last_frame}; keys: ${r.keys.join(", ") || "none"}`;
  } catch {
    // the error box shows what is wrong
  }
});

$("run-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  clearError();
  const button = $("start");
  button.disabled = true;
  try {
    const { job } = await postJSON("/api/ecs/run", requestBody());
    $("frames-panel").hidden = true;
    follow(job);
    const done = await runJob(job, { container: $("run-jobs"), title: "Running Alien Invasion" });
    if (done.status === "done") showFrames(done);
  } catch {
    // postJSON has shown the error
  } finally {
    button.disabled = false;
  }
});
