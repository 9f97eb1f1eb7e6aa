// "Talking head" (paper 02): text → websocket stream of spoken chunks → Web Audio, and the
// animation consumer driven by the audio playback clock; idle life when nobody speaks.
//
// Debug/test API: window.cgvrTalkingHead = { ready, speak(text, opts), stop(),
//   useManualClock(on), setTime(t), frame(), bufferedUntil(), stream() }.
// With the manual clock the page's stream time is whatever setTime() says (no audio is
// played); frame() runs exactly what each animation frame runs and returns what it showed.
import {
  clearError, downloadLink, el, facts, fitCanvas, getJSON, mountLayout, showError, startJob,
} from "/static/kit/kit.js";
import { createViewer } from "/static/kit/gl/viewer.js";
import { loadGLB } from "/static/kit/gl/model.js";

mountLayout("Talking head");
const $ = (id) => document.getElementById(id);
const errorBox = $("th-error");

const S = {
  info: null,
  names: [],
  idle: null,
  viewer: null,
  meshes: [],
  model: new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]),
  pivot: [0, 0, 0],
  ws: null,
  wsReady: null,
  stream: null, // { id, chunks, samples, rate, ended, end, fps, names, sources }
  manual: false,
  manualT: 0,
  ctx: null,
  t0: 0,
  gain: 1, // idle gain: 0 while speaking, back to 1 after a pause
  lastSpeaking: -1e9,
  lastWall: null,
  lastPlayed: -1,
  history: [],
  last: null,
  lastChunk: null,
  idleSince: performance.now() / 1000,
  wasSpeaking: false,
  idleBlinks: 0, // blinks seen while idle (each closing of the eyes counts once)
  eyesClosed: false,
};

// ------------------------------------------------------------------------- set-up
async function init() {
  try {
    S.info = await getJSON("/api/talkinghead/info", { errorBox });
    S.names = S.info.morphs;
    const sel = $("th-preset");
    S.info.presets.forEach((p, i) => sel.append(el("option", { value: String(i) }, p)));
    sel.addEventListener("change", () => {
      if (sel.value !== "") $("th-text").value = S.info.presets[Number(sel.value)];
    });
    const asked = Number(new URLSearchParams(location.search).get("seed"));
    const seed = Number.isInteger(asked) && asked >= 0 ? asked : Math.floor(Math.random() * 1000);
    S.idle = await getJSON(`/api/talkinghead/idle?seconds=120&seed=${seed}`, { errorBox });
    S.viewer = createViewer($("th-view"), { background: [0.93, 0.92, 0.9, 1] });
    const asset = await loadGLB("/api/talkinghead/head.glb");
    asset.morphWeights = () => null; // the page sets the weights each frame
    asset.modelMatrix = () => S.model;
    const ctl = S.viewer.addAsset(asset);
    S.meshes = ctl.meshes;
    const f = S.info.focus;
    const r = S.info.radius;
    S.pivot = [f[0], f[1] - 0.6 * r, f[2] - 0.2 * r];
    S.viewer.frameBounds([f[0] - r * 0.45, f[1] - r * 0.45, f[2] - r * 0.45],
      [f[0] + r * 0.45, f[1] + r * 0.45, f[2] + r * 0.45]);
    Object.assign(S.viewer.camera, { yaw: 0.25, pitch: 0.08 });
    S.viewer.onFrame(() => frame());
    setInterval(reportPlayed, 100);
    $("th-speak").disabled = false;
    $("th-state").textContent = "idle";
    $("th-view").dataset.ready = "1";
    api.ready = true;
  } catch (err) {
    showError(`could not load the head: ${err.message ?? err}`, errorBox);
  }
}

// ------------------------------------------------------------------------- websocket
function socket() {
  if (S.ws && S.ws.readyState <= 1) return S.wsReady;
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  S.ws = new WebSocket(`${proto}//${location.host}/api/talkinghead/stream`);
  S.ws.binaryType = "arraybuffer";
  S.wsReady = new Promise((resolve, reject) => {
    S.ws.addEventListener("open", () => resolve(S.ws), { once: true });
    S.ws.addEventListener("error", () => reject(new Error("the speech connection failed")),
      { once: true });
  });
  S.ws.addEventListener("message", (ev) => onMessage(ev.data));
  S.ws.addEventListener("close", () => {
    if (S.stream && !S.stream.ended) {
      S.stream.ended = true;
      S.stream.end = S.stream.samples / S.stream.rate;
    }
  });
  return S.wsReady;
}

function onMessage(data) {
  if (typeof data === "string") {
    const m = JSON.parse(data);
    if (m.type === "error") {
      showError(m.error, errorBox);
      if (S.stream && !S.stream.ended) { S.stream.ended = true; S.stream.end = bufferedUntil(); }
      setButtons();
    } else if (m.type === "start") {
      S.stream = { id: m.stream, chunks: [], samples: 0, rate: 22050, ended: false, end: Infinity,
        fps: m.fps, names: m.names, sources: [], visemeSet: m.viseme_set, warnings: [] };
      S.t0 = null;
      setButtons();
    } else if (m.type === "end" && S.stream && S.stream.id === m.stream) {
      S.stream.ended = true;
      S.stream.end = S.stream.samples / S.stream.rate;
      S.stream.warnings = m.warnings ?? [];
      showFacts();
    }
    return;
  }
  if (!S.stream) return;
  addChunk(parseChunk(data));
}

/** The binary chunk: uint32 header length | JSON | pad | int16 audio | pad | float32 weights. */
function parseChunk(buf) {
  const n = new DataView(buf).getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  let off = 4 + n;
  off += (4 - (off % 4)) % 4;
  const n_pcm = header.has_audio ? header.n_samples : 0;
  const pcm = new Int16Array(buf, off, n_pcm);
  off += 2 * n_pcm;
  off += (4 - (off % 4)) % 4;
  const B = S.stream.names.length;
  const weights = new Float32Array(buf, off, header.n_frames * B);
  return { ...header, pcm, weights };
}

function addChunk(c) {
  const st = S.stream;
  st.rate = c.sample_rate;
  // the chunk plays right after the previous one: its place on the clock is the audio so far
  c.offset = st.samples / st.rate;
  st.samples += c.n_samples;
  st.chunks.push(c);
  if (!S.manual && c.has_audio && c.n_samples) schedule(c);
}

function schedule(c) {
  if (!S.ctx) S.ctx = new AudioContext();
  const ctx = S.ctx;
  if (ctx.state === "suspended") ctx.resume();
  if (S.t0 === null) S.t0 = ctx.currentTime + 0.15;
  let when = S.t0 + c.offset;
  if (when < ctx.currentTime + 0.02) { // an underrun: the clock waits for the audio
    S.t0 += ctx.currentTime + 0.05 - when;
    when = S.t0 + c.offset;
  }
  const buf = ctx.createBuffer(1, c.n_samples, c.sample_rate);
  const ch = buf.getChannelData(0);
  for (let i = 0; i < c.n_samples; i++) ch[i] = c.pcm[i] / 32768;
  const src = ctx.createBufferSource();
  src.buffer = buf;
  src.connect(ctx.destination);
  src.start(when);
  S.stream.sources.push(src);
}

function bufferedUntil() {
  return S.stream ? S.stream.samples / S.stream.rate : 0;
}

/** The stream time being heard now (seconds), or null without a stream. */
function streamTime() {
  const st = S.stream;
  if (!st) return null;
  let t;
  if (S.manual) t = S.manualT;
  else {
    if (!S.ctx || S.t0 === null) return 0;
    const ts = S.ctx.getOutputTimestamp?.();
    let heard = S.ctx.currentTime - (S.ctx.outputLatency || 0);
    if (ts && ts.contextTime > 0 && ts.performanceTime > 0) {
      heard = ts.contextTime + (performance.now() - ts.performanceTime) / 1000;
    }
    t = heard - S.t0;
  }
  return Math.max(0, Math.min(t, bufferedUntil()));
}

let lastReport = 0;
function reportPlayed(soon = false) {
  const t = streamTime();
  if (t === null || !S.ws || S.ws.readyState !== 1 || !S.stream || S.stream.ended) return;
  if (t === S.lastPlayed) return;
  if (soon && performance.now() - lastReport < 10) return;
  lastReport = performance.now();
  S.lastPlayed = t;
  S.ws.send(JSON.stringify({ type: "played", t }));
}

// ------------------------------------------------------------------------- the consumer
function chunkAt(t) {
  const cs = S.stream?.chunks ?? [];
  let lo = 0, hi = cs.length - 1, k = -1;
  while (lo <= hi) {
    const mid = (lo + hi) >> 1;
    if (cs[mid].offset <= t) { k = mid; lo = mid + 1; } else hi = mid - 1;
  }
  if (k < 0) return null;
  const c = cs[k];
  return t < c.offset + c.n_samples / c.sample_rate ? c : null;
}

function visemeIn(c, local) {
  const v = c.visemes;
  let lo = 0, hi = v.length - 1, k = -1;
  while (lo <= hi) {
    const mid = (lo + hi) >> 1;
    if (v[mid][0] <= local) { k = mid; lo = mid + 1; } else hi = mid - 1;
  }
  if (k >= 0 && local < v[k][1]) return v[k][2];
  return S.stream.visemeSet === "preston-blair" ? "rest" : "sil";
}

function mouthAt(c, local, out) {
  const B = S.names.length;
  if (!c.n_frames) return;
  const x = Math.max(0, (local - c.frame_t0) * c.fps);
  const f0 = Math.min(c.n_frames - 1, Math.floor(x));
  const f1 = Math.min(c.n_frames - 1, f0 + 1);
  const a = Math.min(1, x - f0);
  for (let b = 0; b < B; b++) {
    out[b] = (1 - a) * c.weights[f0 * B + b] + a * c.weights[f1 * B + b];
  }
}

function idleAt(seconds) {
  const I = S.idle;
  const F = I.weights.length;
  const f = Math.floor(seconds * I.fps) % F;
  return { values: I.weights[f], head: I.head[f] };
}

function rotation(pitch, yaw, roll) {
  const d = Math.PI / 180;
  const [cx, sx, cy, sy, cz, sz] = [Math.cos(pitch * d), Math.sin(pitch * d), Math.cos(yaw * d),
    Math.sin(yaw * d), Math.cos(roll * d), Math.sin(roll * d)];
  // R = Rx · Ry · Rz, column-major
  const r = [
    cy * cz, cx * sz + sx * sy * cz, sx * sz - cx * sy * cz,
    -cy * sz, cx * cz - sx * sy * sz, sx * cz + cx * sy * sz,
    sy, -sx * cy, cx * cy,
  ];
  const [px, py, pz] = S.pivot;
  const m = new Float32Array(16);
  m[0] = r[0]; m[1] = r[1]; m[2] = r[2];
  m[4] = r[3]; m[5] = r[4]; m[6] = r[5];
  m[8] = r[6]; m[9] = r[7]; m[10] = r[8];
  m[12] = px - (r[0] * px + r[3] * py + r[6] * pz);
  m[13] = py - (r[1] * px + r[4] * py + r[7] * pz);
  m[14] = pz - (r[2] * px + r[5] * py + r[8] * pz);
  m[15] = 1;
  return m;
}

/** One animation frame: the mouth at the audio clock's time, idle life laid over it. */
function frame() {
  if (!S.idle || !S.meshes.length) return null;
  const wall = performance.now() / 1000;
  const first = S.lastWall === null;
  const dt = first ? 0 : Math.min(0.25, wall - S.lastWall);
  S.lastWall = wall;
  const t = streamTime();
  const st = S.stream;
  const B = S.names.length;
  const w = new Float32Array(B);
  let shown = st?.visemeSet === "preston-blair" ? "rest" : "sil";
  let speaking = false;
  let chunk = null;
  if (st && t !== null) {
    chunk = chunkAt(t);
    if (chunk !== S.lastChunk) { S.lastChunk = chunk; reportPlayed(true); } // a new clause heard
    if (chunk) {
      const local = t - chunk.offset;
      mouthAt(chunk, local, w);
      shown = visemeIn(chunk, local);
    }
    speaking = Boolean(chunk) || (!st.ended && t < bufferedUntil() - 1e-6) ||
      (!st.ended && st.chunks.length === 0 && liveSent === null);
  }
  if (speaking) S.lastSpeaking = wall;
  // the paper's idle timer: it starts again when the head falls idle (1.5 s after speech)
  if (speaking) S.wasSpeaking = true;
  else if (S.wasSpeaking) { S.wasSpeaking = false; S.idleSince = wall + 1.5; }
  // idle is interrupted when speech starts (fades out in 0.2 s) and resumes 1.5 s after it
  const target = speaking ? 0 : (wall - S.lastSpeaking > 1.5 ? 1 : S.gain);
  const rate = target < S.gain ? 5 : 1;
  S.gain += Math.sign(target - S.gain) * Math.min(Math.abs(target - S.gain), rate * dt);
  if (first) S.gain = target;
  const idle = idleAt(Math.max(0, wall - S.idleSince));
  S.idle.names.forEach((name, k) => {
    const b = S.names.indexOf(name);
    if (b < 0) return;
    const blink = name.startsWith("eyeBlink");
    const g = blink ? Math.max(S.gain, 0.6) : S.gain; // people blink while they talk
    w[b] = Math.max(w[b], Math.min(1, idle.values[k] * g));
  });
  const sway = 0.35 + 0.65 * S.gain;
  S.model = rotation(idle.head[0] * sway, idle.head[1] * sway, idle.head[2] * sway);
  S.meshes.forEach((m) => m.setMorphWeights(w));
  const weights = {};
  S.names.forEach((n, b) => { weights[n] = w[b]; });
  const closed = (weights.eyeBlinkLeft ?? 0) > 0.8;
  if (closed && !S.eyesClosed && !speaking) S.idleBlinks++;
  S.eyesClosed = closed;
  S.last = { t, viseme: shown, speaking, weights, gain: S.gain, idleBlinks: S.idleBlinks };
  ui(S.last, chunk);
  return S.last;
}

// ------------------------------------------------------------------------- UI
let lastUi = 0;
function ui(f, chunk) {
  S.history.push({ wall: performance.now(), jaw: f.weights.jawOpen ?? 0, v: f.viseme,
    speaking: f.speaking });  // fmt
  const old = performance.now() - 4000;
  let drop = 0;
  while (drop < S.history.length && S.history[drop].wall < old) drop++;
  drop = Math.max(drop, S.history.length - 600); // a fast (manual) clock: keep it small
  if (drop > 0) S.history.splice(0, drop);
  if (performance.now() - lastUi < 60) return;
  lastUi = performance.now();
  $("th-viseme").textContent = f.viseme;
  $("th-state").textContent = f.speaking ? `speaking ${f.t.toFixed(2)} s` : "idle";
  if (chunk && f.t !== null) {
    const local = f.t - chunk.offset;
    const now = chunk.words.filter((w) => w[0] <= local).length - 1;
    const spans = chunk.words.map((w, i) => el("span", { class: i === now ? "th-now" : undefined },
      `${w[1]} `));
    $("th-words").replaceChildren(...spans);
  }
  drawTimeline();
  setButtons();
}

function drawTimeline() {
  const { ctx, W, H, dpr } = fitCanvas($("th-timeline"));
  const now = performance.now();
  const x = (wall) => W - ((now - wall) / 4000) * W;
  ctx.fillStyle = "#e6e3de";
  S.history.forEach((h) => { if (!h.speaking) ctx.fillRect(x(h.wall), 0, 2 * dpr, H * 0.3); });
  ctx.strokeStyle = "#2f6fb0";
  ctx.lineWidth = 1.5 * dpr;
  ctx.beginPath();
  S.history.forEach((h, i) => {
    const y = H - 4 * dpr - h.jaw * (H * 0.65);
    if (i) ctx.lineTo(x(h.wall), y); else ctx.moveTo(x(h.wall), y);
  });
  ctx.stroke();
  ctx.fillStyle = "#333";
  ctx.font = `${Math.round(10 * dpr)}px sans-serif`;
  let prev = null;
  S.history.forEach((h) => {
    if (h.v !== prev && h.speaking) ctx.fillText(h.v, x(h.wall), H * 0.22);
    prev = h.v;
  });
}

function setButtons() {
  const busy = Boolean(S.stream && (!S.stream.ended || (S.last && S.last.speaking)));
  const liveOpen = $("th-live").checked && liveSent !== null && S.stream && !S.stream.ended;
  $("th-speak").disabled = !api.ready || (busy && !liveOpen);
  $("th-speak").textContent = liveOpen ? "Done" : "Speak";
  $("th-stop").disabled = !busy;
}

function showFacts() {
  const st = S.stream;
  if (!st) return;
  $("th-facts").replaceChildren(...facts([
    ["Spoken", `${(st.samples / st.rate).toFixed(2)} s in ${st.chunks.length} chunk(s)`],
    ["Visemes", st.chunks.reduce((n, c) => n + c.visemes.length, 0)],
    ["Set", st.visemeSet],
    ...(st.warnings.length ? [["Notes", st.warnings.join("; ")]] : []),
  ]).childNodes);
}

// ------------------------------------------------------------------------- actions
async function speak(text, { visemes, rate, audio, live = false } = {}) {
  clearError(errorBox);
  if (!live && (!text || !text.trim())) {
    showError("the message is empty; type something for the head to say", errorBox);
    return;
  }
  stop();
  if (!S.manual) {
    if (!S.ctx) S.ctx = new AudioContext();
    await S.ctx.resume();
  }
  S.manualT = 0;
  const ws = await socket();
  ws.send(JSON.stringify({ type: "say", text, visemes: visemes ?? $("th-visemes").value,
    rate: Number(rate ?? $("th-rate").value), audio: audio ?? !S.manual, live }));
}

// live typing: what is added at the end of the box goes to the server's producer as it comes
let liveSent = null;
async function onType() {
  if (!$("th-live").checked) return;
  const value = $("th-text").value;
  const live = S.stream && !S.stream.ended && liveSent !== null;
  if (!live) {
    liveSent = value;
    await speak(value, { live: true });
    return;
  }
  if (!value.startsWith(liveSent)) { liveSent = value; return; } // edits cannot be unsaid
  const added = value.slice(liveSent.length);
  liveSent = value;
  if (added && S.ws?.readyState === 1) S.ws.send(JSON.stringify({ type: "type", text: added }));
}
$("th-text").addEventListener("input", () => {
  onType().catch((err) => showError(err.message ?? String(err), errorBox));
});

function stop() {
  const st = S.stream;
  if (!st || (st.ended && !(S.last && S.last.speaking))) return;
  if (S.ws && S.ws.readyState === 1 && !st.ended) S.ws.send(JSON.stringify({ type: "stop" }));
  st.sources.forEach((s) => { try { s.stop(); } catch { /* not started */ } });
  st.ended = true;
  st.end = streamTime() ?? 0;
  st.chunks = st.chunks.filter((c) => c.offset < st.end);
}

$("th-speak").addEventListener("click", () => {
  if ($("th-live").checked && S.stream && !S.stream.ended && liveSent !== null) {
    S.ws.send(JSON.stringify({ type: "done" })); // the message is complete
    liveSent = null;
    return;
  }
  speak($("th-text").value).catch((err) => showError(err.message ?? String(err), errorBox));
});
$("th-stop").addEventListener("click", stop);
// the same message as files: the head's .glb (visemes, idle life), the WAV, Polly speech marks
$("th-render").addEventListener("click", async () => {
  clearError(errorBox);
  const text = $("th-text").value;
  if (!text.trim()) {
    showError("the message is empty; type something for the head to say", errorBox);
    return;
  }
  $("th-render").disabled = true;
  try {
    const done = await startJob("/api/talkinghead/render", {
      text, visemes: $("th-visemes").value, rate: Number($("th-rate").value),
    }, { container: $("th-jobs"), title: "Rendering the message", errorBox, jobErrorBox: errorBox });
    if (done.status === "done") {
      $("th-downloads").replaceChildren(...done.outputs.map((o) => downloadLink(o)));
    }
  } catch {
    // the error box shows it
  } finally {
    $("th-render").disabled = false;
  }
});
$("th-rate").addEventListener("input", () => { $("th-rate-value").textContent = $("th-rate").value; });

const api = {
  ready: false,
  speak: (text, opts) => speak(text, opts),
  stop,
  useManualClock(on) { S.manual = Boolean(on); S.manualT = 0; },
  setTime(t) { S.manualT = Number(t); },
  frame,
  bufferedUntil,
  stream: () => (S.stream ? { id: S.stream.id, ended: S.stream.ended, end: S.stream.end,
    chunks: S.stream.chunks.length, samples: S.stream.samples, rate: S.stream.rate } : null),
};
window.cgvrTalkingHead = api;
init();
