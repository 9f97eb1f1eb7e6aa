// "AR: track a plane": reference + region → tracking job (video, CSV, plot) or live over a websocket.
import {
  clearError,
  downloadLink,
  facts,
  getJSON,
  mountLayout,
  postForm,
  postJSON,
  runJob,
  showError,
  uploadForm,
} from "/static/kit/kit.js";
import { createOverlay, rodrigues } from "./ar-gl.js";

mountLayout("AR: track a plane");
const $ = (id) => document.getElementById(id);

const state = {
  ref: null, // {upload, width, height, image}
  region: null, // [x, y, w, h] in reference px, or null (whole image)
  points: [],
  video: null, // {upload, ...info, url}
  object: null, // uploaded mesh id
};

// -- geometry shared by the live view -------------------------------------------------------

function cubeFaces(size) {
  const s = size / 2;
  const v = [];
  for (const z of [0, size]) for (const [x, y] of [[-s, -s], [s, -s], [s, s], [-s, s]]) v.push([x, y, z]);
  const faces = [
    [[4, 5, 6, 7], [242, 191, 51]], [[0, 3, 2, 1], [102, 102, 102]],
    [[1, 2, 6, 5], [217, 64, 64]], [[0, 4, 7, 3], [64, 153, 230]],
    [[2, 3, 7, 6], [77, 204, 89]], [[0, 1, 5, 4], [191, 102, 217]],
  ];
  return { v, faces };
}

/** 2-D fallback where the browser has no WebGL2: the cube or the uploaded mesh (painter's
 * algorithm, head-light shading) or the axes with pose + K. */
function drawObject(ctx, kind, size, answer, scale, object = null) {
  if (!answer.rvec || kind === "none") return;
  const R = rodrigues(answer.rvec), t = answer.tvec, K = answer.K;
  const cam = (p) => [R[0] * p[0] + R[1] * p[1] + R[2] * p[2] + t[0],
    R[3] * p[0] + R[4] * p[1] + R[5] * p[2] + t[1], R[6] * p[0] + R[7] * p[1] + R[8] * p[2] + t[2]];
  const proj = (c) => [(K[0][0] * c[0] / c[2] + K[0][2]) * scale, (K[1][1] * c[1] / c[2] + K[1][2]) * scale];
  if (kind === "axes") {
    const o = proj(cam([0, 0, 0]));
    for (const [axis, color] of [[[size, 0, 0], "#f33"], [[0, size, 0], "#3c3"], [[0, 0, size], "#39f"]]) {
      const c = cam(axis);
      if (c[2] <= 0) continue;
      const p = proj(c);
      ctx.strokeStyle = color;
      ctx.lineWidth = 4;
      ctx.beginPath(); ctx.moveTo(o[0], o[1]); ctx.lineTo(p[0], p[1]); ctx.stroke();
    }
    return;
  }
  const { v, faces } = kind === "mesh" && object ? meshFaces(object) : cubeFaces(size);
  const cv = v.map(cam);
  if (cv.some((c) => c[2] <= 0)) return;
  const pv = cv.map(proj);
  const order = faces.map((f) => {
    const cs = f[0].map((i) => cv[i]);
    const depth = cs.reduce((a, c) => a + c[2], 0) / cs.length;
    const e1 = cs[1].map((x, k) => x - cs[0][k]), e2 = cs[2].map((x, k) => x - cs[0][k]);
    const n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
    const ctr = [0, 1, 2].map((k) => cs.reduce((a, c) => a + c[k], 0) / cs.length);
    const lam = Math.abs(n[0] * ctr[0] + n[1] * ctr[1] + n[2] * ctr[2]) /
      (Math.hypot(...n) * Math.hypot(...ctr) || 1);
    return { f, depth, k: 0.35 + 0.65 * lam };
  }).sort((a, b) => b.depth - a.depth);
  for (const { f, k } of order) {
    const [idx, col] = f;
    ctx.fillStyle = `rgb(${col.map((c) => Math.round(c * k)).join(",")})`;
    ctx.beginPath();
    idx.forEach((i, j) => (j ? ctx.lineTo(pv[i][0], pv[i][1]) : ctx.moveTo(pv[i][0], pv[i][1])));
    ctx.closePath();
    ctx.fill();
  }
}

/** The fitted mesh the server sent as painter's-algorithm faces (triangles, 0–255 colours). */
function meshFaces(object) {
  const P = object.positions, T = object.triangles, C = object.colors;
  const v = [];
  for (let i = 0; i < P.length; i += 3) v.push([P[i], P[i + 1], P[i + 2]]);
  const faces = [];
  for (let t = 0; t < T.length; t += 3) {
    const idx = [T[t], T[t + 1], T[t + 2]];
    const col = [0, 1, 2].map((k) => (255 * idx.reduce((a, i) => a + C[3 * i + k], 0)) / 3);
    faces.push([idx, col]);
  }
  return { v, faces };
}

// -- 1. reference and region ----------------------------------------------------------------

function drawReference() {
  const ref = state.ref;
  if (!ref?.image) return;
  const canvas = $("ar-ref-canvas");
  const scale = Math.min(1, 760 / ref.width);
  canvas.width = Math.round(ref.width * scale);
  canvas.height = Math.round(ref.height * scale);
  canvas.dataset.scale = String(scale);
  const ctx = canvas.getContext("2d");
  ctx.drawImage(ref.image, 0, 0, canvas.width, canvas.height);
  ctx.fillStyle = "rgba(255, 230, 0, 0.9)";
  for (const [x, y] of state.points) ctx.fillRect(x * scale - 1.5, y * scale - 1.5, 3, 3);
  if (state.region) {
    const [x, y, w, h] = state.region.map((v) => v * scale);
    ctx.strokeStyle = "#0f0";
    ctx.lineWidth = 2;
    ctx.strokeRect(x, y, w, h);
  }
}

async function loadFeatures() {
  const errorBox = $("ar-ref-error");
  clearError(errorBox);
  $("ar-ref-facts").replaceChildren();
  try {
    const answer = await postJSON(`/api/ar/reference/${state.ref.upload}/features`,
      { region: state.region }, { errorBox });
    state.points = answer.points;
    $("ar-ref-facts").replaceChildren(...facts([
      ["Image", `${state.ref.width} × ${state.ref.height} px`],
      ["Plane region", state.region ? state.region.map(Math.round).join(", ") : "whole image"],
      ["SIFT features", answer.features],
    ]).childNodes);
    $("ar-ref-facts").dataset.features = String(answer.features);
  } catch {
    state.points = [];
  }
  drawReference();
  updateButtons();
}

async function showReference(info, file) {
  const image = new Image();
  image.src = URL.createObjectURL(file);
  await image.decode();
  state.ref = { ...info, image };
  state.region = null;
  state.points = [];
  $("ar-ref-result").hidden = false;
  await loadFeatures();
}

function canvasPoint(event) {
  const canvas = $("ar-ref-canvas");
  const rect = canvas.getBoundingClientRect();
  const scale = Number(canvas.dataset.scale || 1);
  const x = ((event.clientX - rect.left) * canvas.width) / rect.width / scale;
  const y = ((event.clientY - rect.top) * canvas.height) / rect.height / scale;
  return [Math.max(0, Math.min(state.ref.width, x)), Math.max(0, Math.min(state.ref.height, y))];
}

let dragStart = null;
$("ar-ref-canvas").addEventListener("pointerdown", (e) => {
  if (!state.ref) return;
  dragStart = canvasPoint(e);
  $("ar-ref-canvas").setPointerCapture(e.pointerId);
});
$("ar-ref-canvas").addEventListener("pointermove", (e) => {
  if (!dragStart) return;
  const [x, y] = canvasPoint(e);
  state.region = [Math.min(x, dragStart[0]), Math.min(y, dragStart[1]),
    Math.abs(x - dragStart[0]), Math.abs(y - dragStart[1])];
  drawReference();
});
$("ar-ref-canvas").addEventListener("pointerup", async (e) => {
  if (!dragStart) return;
  const [x, y] = canvasPoint(e);
  const w = Math.abs(x - dragStart[0]), h = Math.abs(y - dragStart[1]);
  state.region = w >= 8 && h >= 8 ? [Math.min(x, dragStart[0]), Math.min(y, dragStart[1]), w, h] : null;
  dragStart = null;
  await loadFeatures();
});
$("ar-region-reset").addEventListener("click", async () => {
  state.region = null;
  await loadFeatures();
});

$("ar-ref-form").append(uploadForm({
  action: "/api/ar/reference",
  label: "Reference image (PNG, JPEG)",
  accept: ".png,.jpg,.jpeg,.bmp,.webp,image/*",
  id: "ar-ref-file",
  submitLabel: "Upload",
  errorBox: $("ar-ref-error"),
  onResult: showReference,
}));

// -- 2. video, object, tracking job ---------------------------------------------------------

function showVideo(info, file) {
  if (state.video?.url) URL.revokeObjectURL(state.video.url);
  state.video = { ...info, url: URL.createObjectURL(file) };
  const box = $("ar-video-facts");
  box.replaceChildren(...facts([
    ["Video", info.name],
    ["Size", `${info.width} × ${info.height} px`],
    ["Frames", `${info.frames} at ${Number(info.fps).toFixed(2)} fps`],
  ]).childNodes);
  box.hidden = false;
  updateButtons();
}

$("ar-video-form").append(uploadForm({
  action: "/api/ar/video",
  label: "Video (MP4, WebM)",
  accept: ".mp4,.webm,video/*",
  id: "ar-video-file",
  submitLabel: "Upload",
  errorBox: $("ar-video-error"),
  onResult: showVideo,
}));

$("ar-object-form").append(uploadForm({
  action: "/api/ar/object",
  label: "Mesh (.obj, .glb, .ply)",
  accept: ".obj,.glb,.ply",
  id: "ar-object-file",
  submitLabel: "Upload mesh",
  errorBox: $("ar-video-error"),
  onResult: (info) => {
    state.object = info.upload;
    $("ar-object-form").dataset.triangles = String(info.triangles);
    updateButtons();
  },
}));
$("ar-object").addEventListener("change", () => {
  $("ar-object-form").hidden = $("ar-object").value !== "upload";
  updateButtons();
});

function updateButtons() {
  const needMesh = $("ar-object").value === "upload" && !state.object;
  $("ar-track").disabled = !(state.ref && state.video) || needMesh;
  $("ar-play-live").disabled = !(state.ref && state.video);
}

function drawPlot(canvas, inliers, tracked) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth || 600, h = canvas.clientHeight || 140;
  canvas.width = Math.round(w * dpr);
  canvas.height = Math.round(h * dpr);
  const ctx = canvas.getContext("2d");
  ctx.scale(dpr, dpr);
  ctx.clearRect(0, 0, w, h);
  const max = Math.max(1, ...inliers);
  const n = inliers.length;
  const bw = w / Math.max(n, 1);
  for (let i = 0; i < n; i++) {
    const bh = ((h - 18) * inliers[i]) / max;
    ctx.fillStyle = tracked[i] ? "#3a9" : "#c33";
    ctx.fillRect(i * bw, h - bh - (tracked[i] ? 0 : 0), Math.max(1, bw - 0.5), tracked[i] ? bh : 4);
  }
  ctx.fillStyle = getComputedStyle(canvas).color || "#888";
  ctx.font = "12px sans-serif";
  ctx.fillText(`inliers per frame (max ${max}); red: plane not found`, 4, 12);
}

$("ar-track").addEventListener("click", async () => {
  const errorBox = $("ar-video-error");
  clearError(errorBox);
  const button = $("ar-track");
  button.disabled = true;
  $("ar-track-result").hidden = true;
  try {
    const body = {
      reference: state.ref.upload,
      video: state.video.upload,
      region: state.region,
      object: $("ar-object").value,
      object_upload: state.object,
      object_size: Number($("ar-size").value) || 0.5,
      fov: Number($("ar-fov").value) || 60,
    };
    const { job } = await postJSON("/api/ar/track", body, { errorBox });
    const done = await runJob(job, { container: $("ar-jobs"), title: "Tracking the plane", errorBox });
    if (done.status !== "done") return;
    const r = done.result;
    const video = done.outputs.find((o) => o.name.endsWith(".mp4"));
    // as a blob: the media element's own range requests would be aborted and re-sent
    const out = $("ar-out");
    if (out.src.startsWith("blob:")) URL.revokeObjectURL(out.src);
    out.src = URL.createObjectURL(await (await fetch(video.url)).blob());
    $("ar-track-result").hidden = false;
    drawPlot($("ar-plot"), r.inliers, r.tracked_frames);
    $("ar-track-facts").replaceChildren(...facts([
      ["Frames tracked", `${r.tracked} of ${r.frames}`],
      ["Mean inliers", r.mean_inliers.toFixed(0)],
      ["Speed", `${(r.fps ?? 0).toFixed(1)} frames/s (tracking + drawing)`],
      ["How", Object.entries(r.methods).map(([k, v]) => `${k} ${v}`).join(", ")],
    ]).childNodes);
    $("ar-track-result").dataset.tracked = String(r.tracked);
    $("ar-downloads").replaceChildren(...done.outputs.map((o) => downloadLink(o)));
  } catch {
    // shown in the error box
  } finally {
    updateButtons();
  }
});

// -- sample ---------------------------------------------------------------------------------

$("ar-sample").addEventListener("click", async () => {
  const button = $("ar-sample");
  button.disabled = true;
  const errorBox = $("ar-ref-error");
  clearError(errorBox);
  try {
    const refBlob = await (await fetch("/api/ar/sample/reference.png")).blob();
    const refFile = new File([refBlob], "sample-poster.png", { type: "image/png" });
    const form = new FormData();
    form.append("file", refFile, refFile.name);
    await showReference(await postForm("/api/ar/reference", form, { errorBox }), refFile);
    button.textContent = "Rendering the sample video…";
    const vidBlob = await (await fetch("/api/ar/sample/video.mp4")).blob();
    const vidFile = new File([vidBlob], "sample-video.mp4", { type: "video/mp4" });
    const vform = new FormData();
    vform.append("file", vidFile, vidFile.name);
    showVideo(await postForm("/api/ar/video", vform, { errorBox: $("ar-video-error") }), vidFile);
  } catch (err) {
    if (!(err?.name === "StudioError")) showError(String(err), errorBox);
  } finally {
    button.textContent = "Use the sample poster and video";
    button.disabled = false;
  }
});

// -- 3. live --------------------------------------------------------------------------------

const live = { transport: null, stream: null, running: false, frames: 0, mesh: null };
let overlay; // the WebGL2 object renderer (null: no WebGL2 here, drawn in 2-D)

function stopLive(message = "stopped") {
  live.running = false;
  live.transport?.close();
  live.transport = null;
  live.stream?.getTracks().forEach((t) => t.stop());
  live.stream = null;
  const src = $("ar-live-src");
  src.pause();
  $("ar-stop").disabled = true;
  $("ar-webcam").disabled = false;
  updateButtons();
  $("ar-live-status").textContent = message;
}

function liveStatus(answer, fps) {
  const s = $("ar-live-status");
  s.dataset.frames = String(live.frames);
  s.dataset.tracked = String((Number(s.dataset.tracked) || 0) + (answer.tracked ? 1 : 0));
  s.textContent = answer.tracked
    ? `tracked · ${answer.inliers} inliers · ${answer.method} · ${fps.toFixed(1)} fps · ${answer.ms.toFixed(0)} ms/frame`
    : `searching for the plane… · ${fps.toFixed(1)} fps`;
}

async function startLive(source) {
  const errorBox = $("ar-live-error");
  clearError(errorBox);
  if (!state.ref) {
    showError("upload a reference image (step 1) first", errorBox);
    return;
  }
  const src = $("ar-live-src");
  try {
    if (source === "webcam") {
      if (!navigator.mediaDevices?.getUserMedia) throw new Error("this browser gives no camera access here");
      live.stream = await navigator.mediaDevices.getUserMedia({ video: { width: 640, height: 480 } });
      src.srcObject = live.stream;
    } else {
      src.srcObject = null;
      src.src = state.video.url;
      src.loop = true;
    }
    await src.play();
  } catch (err) {
    showError(`cannot start the ${source === "webcam" ? "webcam" : "video"}: ${err.message ?? err}`, errorBox);
    stopLive("not running");
    return;
  }
  live.running = true;
  live.frames = 0;
  $("ar-live-status").dataset.tracked = "0";
  $("ar-stop").disabled = false;
  $("ar-webcam").disabled = true;
  $("ar-play-live").disabled = true;
  $("ar-live-status").textContent = "connecting…";
  const canvas = $("ar-live-canvas");
  if (overlay === undefined) {
    try {
      overlay = createOverlay($("ar-live-gl"));
    } catch (err) {
      console.warn("WebGL2 overlay unavailable, drawing in 2-D:", err);
      overlay = null;
    }
    $("ar-live-gl").dataset.renderer = overlay ? "webgl2" : "2d";
  }
  overlay?.clear();
  // an uploaded mesh is drawn live as the video job draws it: fetch it fitted on the plane
  live.mesh = null;
  if ($("ar-object").value === "upload" && state.object) {
    const size = Number($("ar-size").value) || 0.5;
    try {
      const obj = await getJSON(`/api/ar/object/${encodeURIComponent(state.object)}/mesh?size=${size}`,
        { errorBox });
      live.mesh = { ...obj, id: state.object };
    } catch {
      stopLive("not running");
      return;
    }
  }
  const grab = document.createElement("canvas");
  let sent = null;
  let t0 = performance.now();
  const region = state.region;
  const fov = Number($("ar-fov").value) || 60;

  // Transport: the websocket when the studio serves one, else one HTTP POST per frame.
  let transport;
  try {
    const { websocket } = await getJSON("/api/ar/live/transport", { errorBox });
    transport = websocket ? await openSocket(region, fov) : await openHttp(region, fov, errorBox);
  } catch (err) {
    if (!(err?.name === "StudioError")) showError(String(err.message ?? err), errorBox);
    stopLive("not running");
    return;
  }
  live.transport = transport;
  $("ar-live-status").textContent = `reference ready (${transport.features} features)`;

  const sendFrame = () => {
    if (!live.running) return;
    const w = src.videoWidth, h = src.videoHeight;
    if (!w || !h) { requestAnimationFrame(sendFrame); return; }
    const scale = Math.min(1, 640 / w);
    grab.width = Math.round(w * scale);
    grab.height = Math.round(h * scale);
    const gctx = grab.getContext("2d", { willReadFrequently: true });
    gctx.drawImage(src, 0, 0, grab.width, grab.height);
    sent = gctx.getImageData(0, 0, grab.width, grab.height);
    grab.toBlob((blob) => { if (blob && live.running) transport.send(blob); }, "image/jpeg", 0.85);
  };

  transport.onAnswer = (answer) => {
    if (!live.running) return;
    if (answer.error) {
      showError(answer.error, errorBox);
      stopLive("stopped: " + answer.error);
      return;
    }
    live.frames += 1;
    const now = performance.now();
    const rate = 1000 / Math.max(1, now - t0);
    t0 = now;
    if (sent) {
      canvas.width = sent.width;
      canvas.height = sent.height;
      const ctx = canvas.getContext("2d");
      ctx.putImageData(sent, 0, 0);
      if (answer.tracked && answer.outline) {
        ctx.strokeStyle = "#0f0";
        ctx.lineWidth = 2;
        ctx.beginPath();
        answer.outline.forEach(([x, y], i) => (i ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
        ctx.closePath();
        ctx.stroke();
      }
      const choice = $("ar-object").value;
      let kind = choice === "axes" || choice === "none" ? choice : "cube";
      if (choice === "upload" && live.mesh) kind = "mesh";
      const size = Number($("ar-size").value) || 0.5;
      if (overlay) overlay.draw(kind, size, answer, sent.width, sent.height, live.mesh);
      else if (answer.tracked) {
        drawObject(ctx, kind, size, answer, 1, live.mesh);
        // what the 2-D fallback drew, for a test to project itself and compare with the pixels
        canvas.dataset.pose = JSON.stringify({ kind, size, rvec: answer.rvec, tvec: answer.tvec,
          K: answer.K, width: sent.width, height: sent.height, frame: answer.frame });
      }
    }
    liveStatus(answer, rate);
    requestAnimationFrame(sendFrame);
  };
  transport.onClose = () => { if (live.running) stopLive("connection closed"); };
  sendFrame();
}

function liveParams(region, fov) {
  const params = new URLSearchParams({ reference: state.ref.upload, fov: String(fov) });
  if (region) params.set("region", region.map((v) => v.toFixed(1)).join(","));
  return params;
}

function openSocket(region, fov) {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(`${proto}//${location.host}/api/ar/live?${liveParams(region, fov)}`);
  const t = { features: 0, onAnswer: () => {}, onClose: () => {},
    send: (blob) => blob.arrayBuffer().then((b) => ws.readyState === WebSocket.OPEN && ws.send(b)),
    close: () => ws.close() };
  return new Promise((resolve, reject) => {
    ws.addEventListener("message", (event) => {
      const answer = JSON.parse(event.data);
      if (answer.ready) { t.features = answer.features; resolve(t); return; }
      if (answer.error && !t.features) { reject(new Error(answer.error)); return; }
      t.onAnswer(answer);
    });
    ws.addEventListener("close", () => { reject(new Error("the live connection closed")); t.onClose(); });
  });
}

async function openHttp(region, fov, errorBox) {
  const { session, features } = await postJSON("/api/ar/live",
    { reference: state.ref.upload, region, fov }, { errorBox });
  const url = `/api/ar/live/${encodeURIComponent(session)}`;
  const t = { features, onAnswer: () => {}, onClose: () => {},
    send: async (blob) => {
      try {
        const r = await fetch(`${url}/frame`, { method: "POST", body: blob,
          headers: { "content-type": "image/jpeg", accept: "application/json" } });
        const body = await r.json().catch(() => ({ error: `the studio answered ${r.status}` }));
        t.onAnswer(r.ok ? body : { error: body.error ?? `the studio answered ${r.status}` });
      } catch {
        t.onAnswer({ error: "lost the connection to the studio" });
      }
    },
    close: () => { fetch(url, { method: "DELETE" }).catch(() => {}); } };
  return t;
}

$("ar-webcam").addEventListener("click", () => startLive("webcam"));
$("ar-play-live").addEventListener("click", () => startLive("video"));
$("ar-stop").addEventListener("click", () => stopLive());
window.addEventListener("resize", drawReference);
