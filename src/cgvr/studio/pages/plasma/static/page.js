// "Plasma": the plasma ball of Lyes & Hawick live in WebGL2 (the paper's four renderings as
// point-sprite shaders), frames streamed as float32 over a websocket, live plots, MP4 jobs.
import { clearError, downloadLink, mountLayout, postJSON, runJob, showError } from "/static/kit/kit.js";
import { lookAt, perspective } from "/static/kit/gl/math.js";

mountLayout("Plasma");
const $ = (id) => document.getElementById(id);
const HEADER = 8;
const METHODS = { charge: 0, energy: 1, sphere: 2, sprite: 3 };

const VS = `#version 300 es
layout(location = 0) in vec3 aPos;
layout(location = 1) in float aCharge;
layout(location = 2) in float aEnergy;
uniform mat4 uView, uProj;
uniform float uSize, uScale, uEScale;
uniform int uMode;
out vec3 vColor;
out float vRadius;
out vec3 vCenter;
void main() {
  vec4 v = uView * vec4(aPos, 1.0);
  gl_Position = uProj * v;
  float d = max(-v.z, 1e-3);
  gl_PointSize = clamp(uScale * uSize / d * (uMode == 3 ? 4.0 : 2.0), 1.0, 128.0);
  vRadius = uSize; vCenter = v.xyz;
  if (uMode == 1) {
    float t = sqrt(clamp(aEnergy * uEScale, 0.0, 1.0));
    vColor = clamp(vec3(0.25 + 1.5 * t, 0.05 + 1.5 * (t - 0.25), 0.05 + 2.0 * (t - 0.55)), 0.0, 1.0);
  } else if (uMode == 3) {
    vColor = aCharge > 0.0 ? vec3(1.0, 0.55, 0.95) : vec3(0.35, 0.55, 1.0);
  } else {
    vColor = aCharge > 0.0 ? vec3(1.0) : vec3(0.22, 0.45, 1.0);
  }
}`;
const FS = `#version 300 es
precision highp float;
precision highp int;
in vec3 vColor; in float vRadius; in vec3 vCenter;
uniform int uMode;
uniform mat4 uProj;
out vec4 outColor;
void main() {
  vec2 p = gl_PointCoord * 2.0 - 1.0;
  p.y = -p.y;
  float d2 = dot(p, p);
  if (d2 >= 1.0) discard;
  if (uMode == 2) {                       // sphere impostor with correct depth (Fig. 7)
    float nz = sqrt(1.0 - d2);
    vec3 n = vec3(p, nz);
    vec3 L = normalize(vec3(-0.4, 0.6, 0.69));
    float lam = max(dot(n, L), 0.0);
    float spec = pow(max(n.z * 0.85 + dot(n.xy, L.xy) * 0.3, 0.0), 24.0) * 0.35;
    vec4 clip = uProj * vec4(vCenter + vec3(0.0, 0.0, nz * vRadius), 1.0);
    gl_FragDepth = 0.5 * clip.z / clip.w + 0.5;
    outColor = vec4(min(vColor * (0.18 + 0.82 * lam) + spec, 1.0), 1.0);
  } else if (uMode == 3) {                // additive gaussian sprite (Fig. 8)
    outColor = vec4(vColor * 0.35 * exp(-4.0 * d2), 1.0);
  } else {                                // textured billboard, alpha blended (Figs. 4, 5)
    float t = 1.0 - d2;
    outColor = vec4(vColor, 0.85 * t * t);
  }
}`;

function compile(gl, type, src) {
  const s = gl.createShader(type);
  gl.shaderSource(s, src);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
  return s;
}

const canvas = $("plasma-canvas");
const gl = canvas.getContext("webgl2", { preserveDrawingBuffer: true });
let prog = null;
const U = {};
const buffers = {};
if (!gl) {
  showError("this browser has no WebGL2; the offline video below still works", $("plasma-error"));
} else {
  prog = gl.createProgram();
  gl.attachShader(prog, compile(gl, gl.VERTEX_SHADER, VS));
  gl.attachShader(prog, compile(gl, gl.FRAGMENT_SHADER, FS));
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
  for (const name of ["uView", "uProj", "uSize", "uScale", "uEScale", "uMode"]) {
    U[name] = gl.getUniformLocation(prog, name);
  }
  const vao = gl.createVertexArray();
  gl.bindVertexArray(vao);
  for (const [i, key, size] of [[0, "pos", 3], [1, "charge", 1], [2, "energy", 1]]) {
    buffers[key] = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, buffers[key]);
    gl.enableVertexAttribArray(i);
    gl.vertexAttribPointer(i, size, gl.FLOAT, false, 0, 0);
  }
}

const cam = { yaw: 30, pitch: 20 };
let frame = null; // { n, step, sps, positions, charges, energies, eScale }
let drawn = 0;
let fpsT0 = performance.now();
let frames = 0;
window.plasmaStats = { fps: 0, framesDrawn: 0, framesReceived: 0, step: 0 };

function upload(buf) {
  const head = new Float32Array(buf, 0, HEADER);
  const n = Math.round(head[0]);
  const positions = new Float32Array(buf, HEADER * 4, 3 * n);
  const charges = new Float32Array(buf, (HEADER + 3 * n) * 4, n);
  const energies = new Float32Array(buf, (HEADER + 4 * n) * 4, n);
  const sorted = Float32Array.from(energies).sort();
  const p99 = sorted[Math.min(n - 1, Math.floor(0.99 * n))] || 1;
  frame = { n, step: head[1], sps: head[2], eScale: 1 / p99 };
  gl.bindBuffer(gl.ARRAY_BUFFER, buffers.pos);
  gl.bufferData(gl.ARRAY_BUFFER, positions, gl.DYNAMIC_DRAW);
  gl.bindBuffer(gl.ARRAY_BUFFER, buffers.charge);
  gl.bufferData(gl.ARRAY_BUFFER, charges, gl.DYNAMIC_DRAW);
  gl.bindBuffer(gl.ARRAY_BUFFER, buffers.energy);
  gl.bufferData(gl.ARRAY_BUFFER, energies, gl.DYNAMIC_DRAW);
  window.plasmaStats.framesReceived += 1;
  window.plasmaStats.step = frame.step;
}

function draw() {
  if (!gl || !frame) return;
  const mode = METHODS[$("method").value];
  const dist = Number($("distance").value);
  const w = canvas.width, h = canvas.height;
  gl.viewport(0, 0, w, h);
  gl.clearColor(0, 0, 0, 1);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  const yaw = cam.yaw * Math.PI / 180, pitch = cam.pitch * Math.PI / 180;
  const eye = [dist * Math.sin(yaw) * Math.cos(pitch), dist * Math.sin(pitch),
    dist * Math.cos(yaw) * Math.cos(pitch)];
  const view = lookAt(eye, [0, 0, 0], [0, 1, 0]);
  const proj = perspective(45 * Math.PI / 180, w / h, 0.05, 200);
  gl.useProgram(prog);
  gl.uniformMatrix4fv(U.uView, false, view);
  gl.uniformMatrix4fv(U.uProj, false, proj);
  gl.uniform1f(U.uSize, 0.015);
  gl.uniform1f(U.uScale, 0.5 * h / Math.tan(22.5 * Math.PI / 180));
  gl.uniform1f(U.uEScale, frame.eScale);
  gl.uniform1i(U.uMode, mode);
  if (mode === 2) {
    gl.enable(gl.DEPTH_TEST); gl.depthMask(true); gl.disable(gl.BLEND);
  } else {
    gl.disable(gl.DEPTH_TEST); gl.enable(gl.BLEND);
    if (mode === 3) gl.blendFunc(gl.ONE, gl.ONE);
    else gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
  }
  gl.drawArrays(gl.POINTS, 0, frame.n);
  drawn += 1;
  window.plasmaStats.framesDrawn = drawn;
}

let ws = null;
let statsTimer = 0;

function loop() {
  draw();
  frames += 1;
  const now = performance.now();
  if (now - fpsT0 > 500) {
    window.plasmaStats.fps = frames * 1000 / (now - fpsT0);
    $("fps").textContent = window.plasmaStats.fps.toFixed(0);
    frames = 0; fpsT0 = now;
  }
  requestAnimationFrame(loop);
}
requestAnimationFrame(loop);

function plotHistogram(h) {
  const c = $("hist"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  const max = Math.max(1, ...h.counts, ...h.fit);
  const bw = c.width / h.counts.length;
  g.fillStyle = "#5a8cff";
  h.counts.forEach((v, i) => g.fillRect(i * bw, c.height - v / max * (c.height - 10), bw - 1, v / max * (c.height - 10)));
  g.strokeStyle = "#ffb347"; g.lineWidth = 2; g.beginPath();
  h.fit.forEach((v, i) => { const x = (i + 0.5) * bw, y = c.height - v / max * (c.height - 10); if (i) g.lineTo(x, y); else g.moveTo(x, y); });
  g.stroke();
}

function plotEnergy(e) {
  const c = $("energy"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  if (e.step.length < 2) return;
  const total = e.kinetic.map((k, i) => k + e.potential[i]);
  const all = [...e.kinetic, ...e.potential, ...total];
  const lo = Math.min(...all), hi = Math.max(...all), span = hi - lo || 1;
  const x0 = e.step[0], xs = (e.step[e.step.length - 1] - x0) || 1;
  for (const [series, colour] of [[e.kinetic, "#ff7043"], [e.potential, "#5a8cff"], [total, "#eeeeee"]]) {
    g.strokeStyle = colour; g.beginPath();
    series.forEach((v, i) => { const x = (e.step[i] - x0) / xs * c.width, y = c.height - 5 - (v - lo) / span * (c.height - 10); if (i) g.lineTo(x, y); else g.moveTo(x, y); });
    g.stroke();
  }
}

function stop() {
  if (ws) { ws.close(); ws = null; }
  clearInterval(statsTimer);
  $("start").disabled = false;
  $("stop").disabled = true;
}

$("plasma-form").addEventListener("submit", (ev) => {
  ev.preventDefault();
  clearError($("plasma-error"));
  stop();
  const q = new URLSearchParams({ n: $("n").value, seed: $("seed").value, damping: $("damping").value });
  const proto = location.protocol === "https:" ? "wss" : "ws";
  ws = new WebSocket(`${proto}://${location.host}/api/plasma/live?${q}`);
  ws.binaryType = "arraybuffer";
  $("start").disabled = true;
  $("stop").disabled = false;
  ws.addEventListener("message", (e) => {
    if (typeof e.data !== "string") {
      upload(e.data);
      $("sps").textContent = frame.sps.toFixed(0);
      $("count").textContent = String(frame.n);
      $("step").textContent = String(frame.step);
      requestAnimationFrame(() => ws?.readyState === 1 && ws.send("frame"));
      return;
    }
    const msg = JSON.parse(e.data);
    if (msg.error) { showError(msg.error, $("plasma-error")); stop(); return; }
    if (msg.ready) {
      $("device").textContent = msg.device === "cuda" ? "GPU (CUDA)" : "CPU (neighbour list)";
      ws.send("frame");
      statsTimer = setInterval(() => ws?.readyState === 1 && ws.send("stats"), 500);
    }
    if (msg.stats) {
      plotHistogram(msg.stats.histogram);
      plotEnergy(msg.stats.energy);
      $("neigh").textContent = msg.stats.neighbours.toFixed(1);
      $("kt").textContent = msg.stats.histogram.kT.toExponential(3);
    }
  });
  ws.addEventListener("close", () => { $("start").disabled = false; $("stop").disabled = true; });
});
$("stop").addEventListener("click", stop);

let dragging = null;
canvas.addEventListener("pointerdown", (e) => { dragging = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
canvas.addEventListener("pointermove", (e) => {
  if (!dragging) return;
  cam.yaw -= (e.clientX - dragging[0]) * 0.4;
  cam.pitch = Math.max(-89, Math.min(89, cam.pitch + (e.clientY - dragging[1]) * 0.4));
  dragging = [e.clientX, e.clientY];
});
canvas.addEventListener("pointerup", () => { dragging = null; });

$("video-form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const box = $("video-error");
  clearError(box);
  $("render").disabled = true;
  try {
    const body = { n: Number($("v-n").value), steps: Number($("v-steps").value), method: $("v-method").value };
    const { job: id } = await postJSON("/api/plasma/video", body, { errorBox: box });
    const job = await runJob(id, { container: $("video-jobs"), title: `Plasma video (${body.method})` });
    if (job.status === "done") {
      const out = job.outputs.find((o) => o.name === "plasma.mp4");
      $("video-out").src = out.url;
      $("video-out").hidden = false;
      $("video-downloads").replaceChildren(downloadLink(out));
    }
  } catch {
    // postJSON already showed the message in the box
  } finally {
    $("render").disabled = false;
  }
});
