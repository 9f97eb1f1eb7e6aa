// "Chroma key": the kiosk. Camera (or the sample visitor) → studio keys and composites at
// real size → the monitor shows you inside the painting. Two frames in flight, so capture,
// keying and display overlap.
import {
  clearError,
  downloadLink,
  facts,
  getJSON,
  mountLayout,
  postJSON,
  runJob,
  showError,
  uploadForm,
} from "/static/kit/kit.js";
import { GLKeyer } from "/static/chromakey/gl-keyer.js";

mountLayout("Chroma key");
const $ = (id) => document.getElementById(id);
const API = "/api/chromakey";
const MAX_IN_FLIGHT = 2;
const CAPTURE_WIDTH = 960;
// A live websocket that closes (a loaded studio misses its keep-alive pings) is reopened after
// these pauses (ms); frames go over HTTP meanwhile, and for good if it will not reopen.
const RECONNECT_DELAYS = [250, 500, 1000, 2000, 4000, 8000];

// A frame sent on a socket that closed before answering: dropped, not an error.
class ConnectionClosed extends Error {}

const state = {
  artworks: [],
  artwork: null,
  height: null, // the decided height (cm): the paper's input box + decision button
  anchorMoved: false,
  source: null, // "camera" | "sample"
  stream: null,
  sampleImage: null,
  running: false,
  inFlight: 0,
  frames: 0,
  started: 0,
  transport: "http",
  socket: null,
  pending: [],
  reconnecting: false,
  reconnects: 0,
  outputUrl: null,
  pendingUrl: null,
  session: Math.random().toString(36).slice(2, 12),
  lastInfo: null,
  gl: null, // the WebGL2 keyer, in "browser" mode
  paintingImage: null,
};

// -- artworks --------------------------------------------------------------------------------

function currentArtwork() {
  return state.artworks.find((a) => a.id === $("ck-artwork").value) ?? state.artworks[0];
}

function showArtwork() {
  const art = currentArtwork();
  if (!art) return;
  state.artwork = art;
  $("ck-painting").src = art.image_url;
  $("ck-painting").alt = art.title;
  state.anchorMoved = false;
  $("ck-anchor").value = String(Math.round((art.anchor.point[0] / art.width) * 1000));
  if (!state.running) {
    $("ck-output").hidden = true;
    $("ck-painting").hidden = false;
  }
  updateRatio();
  sendSettings();
}

function fillArtworks(list, select) {
  state.artworks = list;
  const sel = $("ck-artwork");
  sel.replaceChildren(...list.map((a) => {
    const o = document.createElement("option");
    o.value = a.id;
    o.textContent = `${a.title}${a.artist ? ` — ${a.artist}` : ""}`;
    return o;
  }));
  if (select) sel.value = select;
  showArtwork();
}

function updateRatio() {
  const art = state.artwork;
  if (!art || state.height === null) {
    $("ck-ratio").textContent = "Enter your height and press Decide.";
    return;
  }
  const ref = art.reference;
  const x = state.height / ref.size_cm;
  const px = x * ref.pixels;
  $("ck-ratio").textContent = `${ref.size_cm} : ${state.height} = 1 : ${x.toFixed(3)} — ` +
    `${ref.name} is ${ref.size_cm} cm, so you are ${Math.round(x * 100)} % of it ` +
    `(${px.toFixed(0)} px tall in the picture).`;
}

function decide() {
  clearError();
  const value = Number($("ck-height").value);
  if (!Number.isFinite(value) || value < 50 || value > 250) {
    state.height = null;
    updateRatio();
    showError(`${$("ck-height").value || "nothing"} is not a height between 50 and 250 cm; ` +
      "please enter your height again, in centimetres");
    $("ck-height").focus();
    return false;
  }
  state.height = Math.round(value * 10) / 10;
  updateRatio();
  sendSettings();
  return true;
}

function anchorX() {
  if (!state.anchorMoved || !state.artwork) return null;
  return (Number($("ck-anchor").value) / 1000) * state.artwork.width;
}

// -- transport -----------------------------------------------------------------------------

function calibration() {
  if (!$("ck-measure").checked) return {};
  return { cam_height: $("ck-cam-height").value, cam_pitch: $("ck-cam-pitch").value,
    cam_vfov: $("ck-cam-vfov").value };
}

function settings() {
  const measuring = $("ck-measure").checked;
  return {
    artwork: state.artwork?.id,
    height: measuring ? null : state.height,
    anchor_x: anchorX(),
    session: state.session,
    ...calibration(),
  };
}

function sendSettings() {
  if (state.socket?.readyState === WebSocket.OPEN) state.socket.send(JSON.stringify(settings()));
}

function setLiveState(name) {
  // what the monitor is doing: starting | live | reconnecting | stopped (tests wait on it)
  $("ck-monitor").dataset.state = name;
  $("ck-monitor").dataset.reconnects = String(state.reconnects);
}

function transportLabel() {
  if (state.transport !== "websocket") return state.transport;
  if (state.socket) return state.reconnects ? `websocket (reopened ${state.reconnects}×)` : "websocket";
  return "HTTP while the websocket reopens";
}

async function openTransport() {
  const info = await getJSON(`${API}/live`, { quiet: true }).catch(() => ({}));
  state.transport = "http";
  state.reconnects = 0;
  if (info.ready === false) {
    $("ck-status").textContent = "The studio is preparing the keyer (its first start compiles " +
      "it; this takes a moment)…";
  }
  if (!info.websocket) return;
  if (await openSocket()) state.transport = "websocket";
}

function openSocket() {
  // resolves true once open, false if it could not be opened
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  return new Promise((resolve) => {
    const ws = new WebSocket(`${scheme}://${location.host}${API}/ws`);
    ws.binaryType = "blob";
    let ready = false;
    ws.addEventListener("open", () => {
      ready = true;
      state.socket = ws;
      ws.send(JSON.stringify(settings()));
      resolve(true);
    });
    ws.addEventListener("message", onSocketMessage);
    ws.addEventListener("close", (event) => {
      const current = state.socket === ws;
      if (current) state.socket = null;
      // the frames on their way over this socket will not be answered
      for (const p of state.pending.splice(0)) {
        p.reject(new ConnectionClosed(`the connection closed (${event.code})`));
      }
      if (!ready) resolve(false);
      else if (current && state.running) reconnect(event);
    });
  });
}

async function reconnect(event) {
  if (state.reconnecting) return;
  state.reconnecting = true;
  setLiveState("reconnecting");
  console.warn(`chroma key: the live connection closed (code ${event.code}` +
    `${event.reason ? `: ${event.reason}` : ""}); reopening it, HTTP meanwhile`);
  try {
    for (const delay of RECONNECT_DELAYS) {
      await new Promise((resolve) => setTimeout(resolve, delay));
      if (!state.running) return;
      if (await openSocket()) {
        if (!state.running) {
          state.socket?.close();
          state.socket = null;
          return;
        }
        state.reconnects += 1;
        setLiveState("live");
        return;
      }
    }
    state.transport = "http"; // it will not reopen: one request a frame from now on
    console.warn("chroma key: the websocket did not reopen; frames go over HTTP");
    if (state.running) setLiveState("live");
  } finally {
    state.reconnecting = false;
  }
}

function onSocketMessage(event) {
  if (typeof event.data === "string") {
    const msg = JSON.parse(event.data);
    if (msg.ok) return; // settings acknowledged
    if (msg.settings) { // settings refused: say so, the previous ones stay
      showError(msg.error);
      return;
    }
    const head = state.pending[0];
    if (!head) return;
    if (msg.error) {
      state.pending.shift();
      head.reject(new Error(msg.error));
    } else {
      head.info = msg; // the picture follows as the next binary message
    }
    return;
  }
  const head = state.pending.shift();
  head?.resolve({ blob: event.data, info: head.info ?? {} });
}

function sendFrame(blob) {
  // over the websocket when it is open; over HTTP otherwise (also while it reopens)
  if (state.transport === "websocket" && state.socket?.readyState === WebSocket.OPEN) {
    return new Promise((resolve, reject) => {
      state.pending.push({ resolve, reject, info: null });
      state.socket.send(blob);
    });
  }
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(settings())) if (v !== null && v !== undefined) q.set(k, v);
  return fetch(`${API}/frame?${q}`, { method: "POST", body: blob,
    headers: { "content-type": "image/jpeg" } })
    .then(async (r) => {
      if (!r.ok) {
        const body = await r.json().catch(() => ({}));
        throw new Error(body.error ?? `the studio answered ${r.status}`);
      }
      return { blob: await r.blob(), info: JSON.parse(r.headers.get("X-Cgvr-Info") ?? "{}") };
    });
}

// -- capture loop ----------------------------------------------------------------------------

function captureBlob() {
  const canvas = $("ck-capture");
  const src = state.source === "camera" ? $("ck-video") : state.sampleImage;
  const w0 = state.source === "camera" ? src.videoWidth : src.naturalWidth;
  const h0 = state.source === "camera" ? src.videoHeight : src.naturalHeight;
  if (!w0 || !h0) return Promise.resolve(null);
  const scale = Math.min(1, CAPTURE_WIDTH / w0);
  canvas.width = Math.round(w0 * scale);
  canvas.height = Math.round(h0 * scale);
  canvas.getContext("2d").drawImage(src, 0, 0, canvas.width, canvas.height);
  return new Promise((resolve) => canvas.toBlob(resolve, "image/jpeg", 0.85));
}

function showResult({ blob, info }) {
  if (!state.running) return;
  // A composite counts as shown once the monitor has decoded it: a newer one arriving first
  // replaces it unseen (its URL is released), and the one on screen stays until the next loads.
  if (state.pendingUrl) URL.revokeObjectURL(state.pendingUrl);
  const url = URL.createObjectURL(blob);
  state.pendingUrl = url;
  const out = $("ck-output");
  out.onload = () => {
    if (state.outputUrl && state.outputUrl !== url) URL.revokeObjectURL(state.outputUrl);
    state.outputUrl = url;
    if (state.pendingUrl === url) state.pendingUrl = null;
    frameShown(out, info);
  };
  out.src = url;
}

function frameShown(out, info) {
  if (!state.running) return;
  out.hidden = false;
  $("ck-painting").hidden = true;
  state.frames += 1;
  state.lastInfo = info;
  $("ck-monitor").dataset.frames = String(state.frames);
  if (!state.reconnecting) setLiveState("live");
  $("ck-snapshot").disabled = false;
  const secs = (performance.now() - state.started) / 1000;
  const pl = info.placement;
  $("ck-facts").replaceChildren(...facts([
    ["Frames", state.frames],
    ["Rate", `${(state.frames / Math.max(secs, 1e-3)).toFixed(1)} fps`],
    ["Transport", transportLabel()],
    ["Keying", info.ms !== undefined ? `${info.ms} ms a frame` : "?"],
    ["You", pl ? `${Number(info.height_cm).toFixed(0)} cm (${info.height_source}) → ` +
      `${pl.height_px} px` : "not in view"],
  ]).childNodes);
  const warn = info.warnings?.length ? ` (${info.warnings.join("; ")})` : "";
  $("ck-status").textContent = `Live from the ${state.source === "camera" ? "camera" : "sample"}` +
    ` over ${transportLabel()}.${warn}`;
}

function browserLoop() {
  if (!state.running) return;
  const art = state.artwork;
  const src = state.source === "camera" ? $("ck-video") : state.sampleImage;
  const sw = state.source === "camera" ? src.videoWidth : src.naturalWidth;
  const sh = state.source === "camera" ? src.videoHeight : src.naturalHeight;
  if (sw && sh && state.paintingImage?.complete) {
    const ax = anchorX() ?? art.anchor.point[0];
    const res = state.gl.draw(src, sw, sh, { heightCm: state.height, reference: art.reference,
      anchor: [ax, art.anchor.point[1]] });
    state.frames += 1;
    $("ck-monitor").dataset.frames = String(state.frames);
    $("ck-snapshot").disabled = false;
    const secs = (performance.now() - state.started) / 1000;
    $("ck-facts").replaceChildren(...facts([
      ["Frames", state.frames],
      ["Rate", `${(state.frames / Math.max(secs, 1e-3)).toFixed(1)} fps`],
      ["Transport", "WebGL2 (in the browser)"],
      ["Keying", res.plate ? "against the clean plate (per pixel)" : "against one key colour"],
      ["You", res.placed ? `${state.height} cm → ${res.placed.height_px} px` : "not in view"],
    ]).childNodes);
    $("ck-status").textContent = res.keyed
      ? `Keyed in the browser from the ${state.source}.`
      : "No green sheet in view: the painting is shown alone.";
  }
  requestAnimationFrame(browserLoop);
}

async function startBrowserKeying() {
  if (!state.gl) state.gl = new GLKeyer($("ck-gl"));
  const art = state.artwork;
  state.paintingImage = new Image();
  state.paintingImage.src = art.image_url;
  await state.paintingImage.decode();
  state.gl.setPainting(state.paintingImage, art.width, art.height);
  state.gl.key = null;
  state.gl.plate = null;
  $("ck-gl").hidden = false;
  $("ck-output").hidden = true;
  $("ck-painting").hidden = true;
}

function pump() {
  if (!state.running) return;
  while (state.inFlight < MAX_IN_FLIGHT) {
    state.inFlight += 1;
    captureBlob()
      .then((blob) => (blob ? sendFrame(blob) : null))
      .then((res) => { if (res) showResult(res); })
      .catch((err) => {
        if (err instanceof ConnectionClosed) return; // dropped: the socket reopens
        if (state.running) {
          stop();
          showError(err.message ?? String(err));
        }
      })
      .finally(() => {
        state.inFlight -= 1;
        if (state.running) requestAnimationFrame(pump);
      });
  }
}

async function start(source) {
  clearError();
  if (!$("ck-measure").checked && state.height === null && !decide()) return;
  stop();
  if (source === "camera") {
    if (!navigator.mediaDevices?.getUserMedia) {
      showError("this browser offers no camera here: open the studio at http://127.0.0.1 " +
        "(browsers allow cameras only on secure or local addresses), or use the sample visitor");
      return;
    }
    $("ck-status").textContent = "Asking the browser for the camera…";
    try {
      state.stream = await navigator.mediaDevices.getUserMedia({
        video: { width: { ideal: 1280 }, height: { ideal: 720 } }, audio: false,
      });
    } catch (err) {
      const denied = err?.name === "NotAllowedError" || err?.name === "SecurityError";
      const missing = err?.name === "NotFoundError" || err?.name === "OverconstrainedError";
      $("ck-status").textContent = "The camera is off.";
      $("ck-monitor").dataset.camera = denied ? "denied" : "failed";
      showError(denied
        ? "The browser denied access to the camera. Allow the camera for this page (the " +
          "camera icon in the address bar), then press Start camera again — or use the " +
          "sample visitor."
        : missing
          ? "No camera was found. Connect a camera and press Start camera again, or use the " +
            "sample visitor."
          : `The camera could not be started (${err?.message ?? err}).`);
      return;
    }
    const video = $("ck-video");
    video.srcObject = state.stream;
    video.hidden = false;
    await video.play().catch(() => {});
  } else {
    state.sampleImage = new Image();
    state.sampleImage.src = `${API}/sample.jpg`;
    await state.sampleImage.decode();
  }
  state.source = source;
  state.frames = 0;
  state.started = performance.now();
  if ($("ck-mode").value === "browser") {
    try {
      await startBrowserKeying();
    } catch (err) {
      showError(`${err.message ?? err}`);
      return;
    }
    state.transport = "webgl2";
    state.running = true;
    $("ck-stop").disabled = false;
    setLiveState("live");
    browserLoop();
    return;
  }
  $("ck-gl").hidden = true;
  setLiveState("starting");
  $("ck-status").textContent = "Starting…";
  await openTransport();
  state.running = true;
  $("ck-stop").disabled = false;
  if ($("ck-status").textContent === "Starting…") {
    $("ck-status").textContent = `Starting (${transportLabel()})…`;
  }
  pump();
}

function stop() {
  const was = state.running;
  state.running = false;
  if (was || $("ck-monitor").dataset.state) setLiveState("stopped");
  state.stream?.getTracks().forEach((t) => t.stop());
  state.stream = null;
  $("ck-video").hidden = true;
  state.socket?.close();
  state.socket = null;
  $("ck-stop").disabled = true;
  if (state.frames) $("ck-status").textContent = `Stopped after ${state.frames} frames.`;
}

async function browserSnapshot() {
  const blob = await new Promise((resolve) => $("ck-gl").toBlob(resolve, "image/jpeg", 0.92));
  const r = await fetch(`${API}/snapshot-image`, { method: "POST", body: blob,
    headers: { "content-type": "image/jpeg" } });
  const body = await r.json();
  if (!r.ok) throw new Error(body.error ?? `the studio answered ${r.status}`);
  return body;
}

async function snapshot() {
  clearError();
  try {
    const snap = state.transport === "webgl2"
      ? await browserSnapshot()
      : await postJSON(`${API}/snapshot`, { session: state.session });
    const img = document.createElement("img");
    img.alt = `QR code for ${snap.url}`;
    img.src = `data:image/svg+xml;charset=utf-8,${encodeURIComponent(snap.qr_svg)}`;
    $("ck-qr").replaceChildren(img);
    $("ck-qr").dataset.url = snap.url;
    $("ck-snap-link").href = snap.path;
    $("ck-snap").hidden = false;
  } catch (err) {
    if (state.transport === "webgl2") showError(err.message ?? String(err));
  }
}

// -- file mode -------------------------------------------------------------------------------

async function compositeUpload(info) {
  if (state.height === null && !decide()) return;
  const preview = $("ck-file-preview");
  preview.hidden = true;
  try {
    const { job } = await postJSON(`${API}/upload/${info.upload}/composite`,
      { artwork: state.artwork.id, height: state.height, anchor_x: anchorX() });
    const done = await runJob(job, { container: $("ck-file-jobs"),
      title: `Compositing ${info.name} into ${state.artwork.title}` });
    if (done.status === "done") {
      for (const out of done.outputs) {
        $("ck-file-jobs").append(downloadLink(out));
        if (out.name.endsWith(".png")) {
          preview.src = out.url;
          preview.hidden = false;
        }
      }
    }
  } catch {
    // shown already
  }
}

// -- add an artwork ----------------------------------------------------------------------------

const guide = { upload: null, image: null, scale: 1, clicks: [] };
const STEPS = [
  "Click one end of the reference object (e.g. the top of a person's head).",
  "Click its other end (e.g. the soles).",
  "Click where the visitor should stand (the floor under their feet).",
  "Type the object's real size and press Add the painting.",
];

function drawGuide() {
  const c = $("ck-art-canvas");
  const ctx = c.getContext("2d");
  ctx.drawImage(guide.image, 0, 0, c.width, c.height);
  ctx.lineWidth = 3;
  ctx.strokeStyle = "#ff2d55";
  ctx.fillStyle = "#ff2d55";
  const [a, b, anchor] = guide.clicks;
  for (const p of [a, b]) if (p) ctx.fillRect(p[0] * guide.scale - 4, p[1] * guide.scale - 4, 8, 8);
  if (a && b) {
    ctx.beginPath();
    ctx.moveTo(a[0] * guide.scale, a[1] * guide.scale);
    ctx.lineTo(b[0] * guide.scale, b[1] * guide.scale);
    ctx.stroke();
  }
  if (anchor) {
    ctx.strokeStyle = "#ffd60a";
    ctx.beginPath();
    ctx.arc(anchor[0] * guide.scale, anchor[1] * guide.scale, 7, 0, 2 * Math.PI);
    ctx.stroke();
  }
  $("ck-art-step").textContent = STEPS[Math.min(guide.clicks.length, 3)];
  $("ck-art-save").disabled = guide.clicks.length < 3;
}

async function startGuide(info, file) {
  guide.upload = info.upload;
  guide.clicks = [];
  const url = URL.createObjectURL(file);
  guide.image = new Image();
  guide.image.src = url;
  await guide.image.decode();
  const c = $("ck-art-canvas");
  guide.scale = Math.min(1, 800 / info.width, 600 / info.height);
  c.width = Math.round(info.width * guide.scale);
  c.height = Math.round(info.height * guide.scale);
  $("ck-art-guide").hidden = false;
  drawGuide();
}

$("ck-art-canvas").addEventListener("click", (e) => {
  if (!guide.image || guide.clicks.length >= 3) return;
  const r = e.currentTarget.getBoundingClientRect();
  const sx = e.currentTarget.width / r.width;
  const x = ((e.clientX - r.left) * sx) / guide.scale;
  const y = ((e.clientY - r.top) * sx) / guide.scale;
  guide.clicks.push([Math.round(x * 10) / 10, Math.round(y * 10) / 10]);
  drawGuide();
});
$("ck-art-reset").addEventListener("click", () => {
  guide.clicks = [];
  if (guide.image) drawGuide();
});
$("ck-art-save").addEventListener("click", async () => {
  clearError();
  const size = Number($("ck-art-size").value);
  if (!Number.isFinite(size) || size <= 0) {
    showError("type the reference object's real size in cm (a positive number)");
    return;
  }
  try {
    const art = await postJSON(`${API}/artworks`, {
      upload: guide.upload,
      title: $("ck-art-title").value || "My painting",
      reference_name: $("ck-art-refname").value || "reference",
      size_cm: size,
      p0: guide.clicks[0],
      p1: guide.clicks[1],
      anchor: guide.clicks[2],
    });
    const list = await getJSON(`${API}/artworks`);
    fillArtworks(list, art.id);
    $("ck-art-step").textContent = `Added "${art.title}": choose it in the kiosk above.`;
  } catch {
    // shown by postJSON
  }
});

// -- wiring ----------------------------------------------------------------------------------

$("ck-artwork").addEventListener("change", showArtwork);
$("ck-decide").addEventListener("click", decide);
$("ck-height").addEventListener("keydown", (e) => { if (e.key === "Enter") decide(); });
$("ck-anchor").addEventListener("input", () => { state.anchorMoved = true; sendSettings(); });
$("ck-camera").addEventListener("click", () => start("camera"));
$("ck-sample").addEventListener("click", () => start("sample"));
$("ck-stop").addEventListener("click", stop);
for (const id of ["ck-measure", "ck-cam-height", "ck-cam-pitch", "ck-cam-vfov"]) {
  $(id).addEventListener("change", sendSettings);
}
$("ck-snapshot").addEventListener("click", snapshot);
$("ck-fullscreen").addEventListener("click", () => {
  $("ck-monitor").requestFullscreen?.().catch((err) => showError(`full screen refused: ${err}`));
});

$("ck-file-form").append(uploadForm({
  action: `${API}/upload`,
  label: "Green-screen photo or video",
  accept: "image/png,image/jpeg,image/webp,video/mp4,video/webm",
  id: "ck-file",
  submitLabel: "Upload and composite",
  onResult: compositeUpload,
}));
$("ck-art-form").append(uploadForm({
  action: `${API}/artwork-image`,
  label: "Painting (PNG or JPEG)",
  accept: "image/png,image/jpeg,image/webp",
  id: "ck-art-file",
  submitLabel: "Upload the painting",
  onResult: startGuide,
}));

getJSON(`${API}/artworks`).then((list) => fillArtworks(list)).catch(() => {});
updateRatio();
