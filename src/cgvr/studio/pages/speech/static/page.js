// "Speech": upload or sample → analysis job → plot + accent table; sliders re-select accents.
import {
  downloadLink, el, facts, fitCanvas, formatSeconds, mountLayout, postJSON, showError,
} from "/static/kit/kit.js";
import { playFromMemory, showBlob } from "/static/kit/media.js";
import { recordingJob } from "/static/kit/recording.js";

mountLayout("Speech");
const $ = (id) => document.getElementById(id);
const errorBox = $("speech-error");

let uploadFile = null; // the chosen recording, played from memory once analyzed
let view = null;


function thresholds() {
  return {
    strength_threshold: Number($("thr").value),
    min_gap: Number($("gap").value),
    pause_reward: Number($("reward").value),
  };
}

recordingJob({
  form: { action: "/api/speech/upload", id: "speech-file", chosen: $("speech-chosen") },
  formBox: $("speech-upload"),
  runButton: $("speech-analyze"),
  sampleButton: $("speech-sample"),
  action: "/api/speech/analyze",
  jobs: $("speech-jobs"),
  title: "Analyzing speech",
  errorBox,
  body: (sample, upload) => ({
    ...thresholds(),
    sample,
    upload,
    transcript: $("speech-transcript").value || null,
    fallback: $("speech-fallback").checked,
  }),
  onDone: show,
  onUpload: (info, file) => { uploadFile = file; },
});

function show(job, sample) {
  view = job.result;
  $("speech-result").hidden = false;
  $("speech-facts").replaceChildren(...facts([
    ["Recording", view.name],
    ["Duration", formatSeconds(view.duration)],
    ["Pitch range", `${view.pitch_range[0]}–${view.pitch_range[1]} Hz`],
    ["Words / phones", `${view.words.length} / ${view.phones.length}`],
    ["Phones from", view.phones_source],
    ["Pauses", view.pauses.length],
  ]).childNodes);
  const sampleOut = job.outputs.find((o) => o.name === "sample.wav");
  if (sample && sampleOut) {
    playFromMemory($("speech-player"), sampleOut.url)
      .catch((err) => showError(`could not load the sample audio: ${err}`, errorBox));
  } else if (uploadFile) {
    showBlob($("speech-player"), uploadFile);
  }
  $("speech-notes").replaceChildren(...(view.notes ?? []).map((n) => el("li", {}, n)));
  const links = job.outputs.map((o) => downloadLink(o));
  const fig = el("a", { class: "kit-button", id: "speech-figure", href: "#", target: "_blank" },
    "Fig. 5 at these thresholds (PNG)");
  $("speech-downloads").replaceChildren(fig, ...links);
  render();
}

function showThresholds(t) {
  $("thr-value").textContent = t.strength_threshold.toFixed(2);
  $("gap-value").textContent = `${t.min_gap.toFixed(2)} s`;
  $("reward-value").textContent = t.pause_reward.toFixed(2);
}

function render() {
  if (!view) return;
  const t = thresholds();
  showThresholds(t);
  const q = new URLSearchParams(Object.entries(t).map(([k, v]) => [k, String(v)]));
  const fig = $("speech-figure");
  if (fig) fig.href = `/api/speech/analysis/${view.analysis}/figure.png?${q}`;
  const rows = view.accents.map((a, i) => el("tr", {},
    el("td", {}, i + 1), el("td", {}, a.time.toFixed(3)), el("td", {}, a.strength.toFixed(2)),
    el("td", {}, a.word ?? "–"), el("td", {}, a.vowel ?? "–")));
  $("speech-accents").querySelector("tbody").replaceChildren(...rows);
  $("speech-accents").dataset.count = String(view.accents.length);
  draw();
}

let pending = null;
let inflight = false;
async function reselect() {
  if (!view) return;
  if (inflight) { pending = true; return; }
  inflight = true;
  try {
    const sel = await postJSON(`/api/speech/analysis/${view.analysis}/accents`, thresholds(),
      { errorBox });
    view.accents = sel.accents;
    view.voiced = sel.voiced;
    render();
  } catch {
    // shown
  } finally {
    inflight = false;
    if (pending) { pending = null; reselect(); }
  }
}

for (const id of ["thr", "gap", "reward"]) {
  $(id).addEventListener("input", () => {
    showThresholds(thresholds());
    reselect();
  });
}

// -- the plot: the paper's Fig. 5 on a canvas -----------------------------------------------

function draw() {
  const canvas = $("speech-plot");
  const { ctx, W, H, dpr } = fitCanvas(canvas);
  const css = getComputedStyle(canvas);
  const text = css.getPropertyValue("--text").trim() || "#222";
  const muted = css.getPropertyValue("--muted").trim() || "#888";
  const border = css.getPropertyValue("--border").trim() || "#ccc";
  const left = 84 * dpr;
  const right = 12 * dpr;
  const width = W - left - right;
  const dur = Math.max(view.duration, 1e-3);
  const X = (t) => left + (t / dur) * width;
  const bands = [[0, 0.22], [0.24, 0.58], [0.6, 0.8], [0.82, 1.0]].map(([a, b]) => [a * H, b * H]);
  ctx.font = `${11 * dpr}px sans-serif`;
  ctx.textBaseline = "middle";
  const label = (s, band) => {
    ctx.fillStyle = muted;
    ctx.textAlign = "right";
    ctx.fillText(s, left - 6 * dpr, (band[0] + band[1]) / 2);
  };
  // pauses
  ctx.fillStyle = border;
  ctx.globalAlpha = 0.45;
  for (const p of view.pauses) ctx.fillRect(X(p.start), bands[0][0], X(p.end) - X(p.start), bands[0][1] - bands[0][0]);
  ctx.globalAlpha = 1;
  // waveform
  const [w0, w1] = bands[0];
  const mid = (w0 + w1) / 2;
  const half = (w1 - w0) / 2;
  const peaks = view.peaks;
  const n = peaks.max.length;
  const amp = Math.max(1e-3, ...peaks.max.map(Math.abs), ...peaks.min.map(Math.abs));
  ctx.fillStyle = muted;
  for (let x = 0; x < width; x += 1) {
    const i = Math.min(n - 1, Math.floor((x / width) * n));
    const top = mid - (peaks.max[i] / amp) * half;
    const bottom = mid - (peaks.min[i] / amp) * half;
    ctx.fillRect(left + x, top, 1, Math.max(1, bottom - top));
  }
  label("signal", bands[0]);
  // pitch (blue) and intensity (green)
  const [c0, c1] = bands[1];
  const line = (curve, lo, hi, color) => {
    ctx.strokeStyle = color;
    ctx.lineWidth = 1.6 * dpr;
    ctx.beginPath();
    let pen = false;
    curve.times.forEach((t, i) => {
      const v = curve.values[i];
      if (v === null || !Number.isFinite(v)) { pen = false; return; }
      const y = c1 - ((Math.min(hi, Math.max(lo, v)) - lo) / (hi - lo)) * (c1 - c0);
      if (pen) ctx.lineTo(X(t), y); else ctx.moveTo(X(t), y);
      pen = true;
    });
    ctx.stroke();
  };
  const iv = view.intensity.values.filter((v) => v !== null);
  const itop = iv.length ? Math.max(...iv) : 80;
  line(view.intensity, itop - 50, itop + 3, "#1e9d3c");
  line(view.pitch, view.pitch_range[0] * 0.8, view.pitch_range[1], "#2f5bd3");
  label("pitch / int.", bands[1]);
  // accents: stems with strength
  const [s0, s1] = bands[2];
  ctx.strokeStyle = border;
  ctx.beginPath(); ctx.moveTo(left, s1); ctx.lineTo(left + width, s1); ctx.stroke();
  for (const a of view.accents) {
    const x = X(a.time);
    const y = s1 - a.strength * (s1 - s0) * 0.8;
    ctx.strokeStyle = "#c62828";
    ctx.lineWidth = 2 * dpr;
    ctx.beginPath(); ctx.moveTo(x, s1); ctx.lineTo(x, y); ctx.stroke();
    ctx.globalAlpha = 0.35;
    ctx.beginPath(); ctx.moveTo(x, w0); ctx.lineTo(x, c1); ctx.stroke();
    ctx.globalAlpha = 1;
    ctx.fillStyle = "#c62828";
    ctx.beginPath(); ctx.arc(x, y, 3.5 * dpr, 0, 2 * Math.PI); ctx.fill();
    ctx.fillStyle = text;
    ctx.textAlign = "center";
    ctx.fillText(a.strength.toFixed(2), x, y - 9 * dpr);
  }
  label("PA strength", bands[2]);
  // tiers
  const [t0, t1] = bands[3];
  const tm = (t0 + t1) / 2;
  // one tier: a boundary before each interval and its label centred in it (`shade`: a tint)
  const tier = (items, name, [y0, y1], color, shade = () => false) => items.forEach((it, i) => {
    if (shade(i)) {
      ctx.fillStyle = "rgba(198, 40, 40, 0.15)";
      ctx.fillRect(X(it.start), y0, X(it.end) - X(it.start), y1 - y0);
    }
    ctx.fillStyle = border;
    ctx.fillRect(X(it.start), y0, 1, y1 - y0);
    ctx.fillStyle = color;
    ctx.textAlign = "center";
    ctx.fillText(it[name], (X(it.start) + X(it.end)) / 2, (y0 + y1) / 2, X(it.end) - X(it.start));
  });
  const accented = new Set(view.accents.map((a) => a.word_index));
  tier(view.words, "text", [t0, tm], text, (i) => accented.has(i));
  ctx.font = `${9 * dpr}px sans-serif`;
  tier(view.phones, "phone", [tm, t1], muted);
  ctx.font = `${11 * dpr}px sans-serif`;
  label("words", [t0, tm]);
  label("phones", [tm, t1]);
}

window.addEventListener("resize", () => { if (view) draw(); });
window.addEventListener("error", (e) => showError(String(e.message), errorBox));
