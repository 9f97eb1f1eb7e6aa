// "Planet": generate a fractal planet (job) → WebGL2 globe (shared kit viewer), click a face
// for its quad-tree path and three neighbours, downloads, and a predator–prey simulation.
import {
  clearError,
  downloadLink,
  el,
  facts,
  getJSON,
  mountLayout,
  showError,
  startJob,
} from "/static/kit/kit.js";
import { createViewer } from "/static/kit/gl/viewer.js";

mountLayout("Planet");
const $ = (id) => document.getElementById(id);
const CHILD = "LTCR";
const EDGES = ["right", "bottom", "left"];
const HIGHLIGHT = [[1.0, 0.85, 0.1], [0.95, 0.2, 0.85], [0.1, 0.9, 0.95], [1.0, 0.45, 0.1]];

let viewer = null;
let globe = null; // the kit mesh
let highlight = null;
let lattice = null; // parsed viewer.bin
let params = null; // the request that made the current planet
let animation = null;

function readParams() {
  const num = (id) => ($(id).value.trim() === "" ? null : Number($(id).value));
  return {
    levels: num("levels"),
    water: num("water"),
    variance: num("variance"),
    roughness: num("roughness"),
    seed: num("seed"),
    base: $("base").value,
    ice_latitude: num("ice"),
    map_width: num("map-width"),
  };
}

function parseViewer(buffer) {
  const head = new DataView(buffer, 0, 16);
  const magic = String.fromCharCode(...new Uint8Array(buffer, 0, 4));
  if (magic !== "PLNT") throw new Error("viewer data is not a planet file");
  const V = head.getUint32(4, true), F = head.getUint32(8, true), nbase = head.getUint32(12, true);
  let o = 16;
  const take = (Type, n) => { const a = new Type(buffer, o, n); o += n * Type.BYTES_PER_ELEMENT; return a; };
  const positions = take(Float32Array, 3 * V);
  const normals = take(Float32Array, 3 * V);
  const faces = take(Uint32Array, 3 * F);
  const neighbours = take(Int32Array, 3 * F);
  const colors = take(Uint8Array, 3 * F);
  const levels = Math.round(Math.log(F / nbase) / Math.log(4));
  return { V, F, nbase, levels, positions, normals, faces, neighbours, colors };
}

/** Unshared vertices: three per face, so each face has its own colour (the lattice's cells). */
function expand(lat, faceColors, scale = 1.0, only = null) {
  const list = only ?? null;
  const n = list ? list.length : lat.F;
  const pos = new Float32Array(9 * n), nor = new Float32Array(9 * n), col = new Float32Array(9 * n);
  for (let k = 0; k < n; k++) {
    const f = list ? list[k] : k;
    for (let c = 0; c < 3; c++) {
      const v = lat.faces[3 * f + c];
      for (let i = 0; i < 3; i++) {
        pos[9 * k + 3 * c + i] = lat.positions[3 * v + i] * scale;
        nor[9 * k + 3 * c + i] = lat.normals[3 * v + i];
        col[9 * k + 3 * c + i] = list ? HIGHLIGHT[k][i] : faceColors[3 * f + i] / 255;
      }
    }
  }
  return { positions: pos, normals: nor, colors: col };
}

function ensureViewer() {
  if (viewer) return viewer;
  const canvas = $("globe");
  viewer = createViewer(canvas, { background: [0.04, 0.05, 0.09, 1], preserveDrawingBuffer: true });
  viewer.frameBounds([-1.05, -1.05, -1.05], [1.05, 1.05, 1.05]);
  viewer.camera.distance = 3.0;
  let down = null;
  canvas.addEventListener("pointerdown", (e) => { down = [e.clientX, e.clientY]; });
  canvas.addEventListener("pointerup", (e) => {
    if (!down || Math.hypot(e.clientX - down[0], e.clientY - down[1]) > 4) return;
    selectAt(e.clientX, e.clientY);
  });
  $("wireframe").addEventListener("change", (e) => viewer.setWireframe(e.target.checked));
  $("lighting").addEventListener("change", (e) => viewer.setLighting(e.target.checked));
  return viewer;
}

function showGlobe(lat, faceColors) {
  ensureViewer();
  globe?.dispose();
  globe = viewer.addMesh({ ...expand(lat, faceColors), name: "planet" });
  $("globe").dataset.faces = String(lat.F);
}

function facePath(lat, f) {
  const digits = [];
  let x = f;
  for (let i = 0; i < lat.levels; i++) { digits.push(CHILD[x & 3]); x >>= 2; }
  const base = x;
  const tail = digits.reverse().join("");
  return lat.nbase === 4 ? CHILD[base] + tail : `face ${base} of 20 / ${tail || "(base)"}`;
}

async function selectFace(f) {
  const lat = lattice;
  const nbrs = [0, 1, 2].map((e) => lat.neighbours[3 * f + e]);
  highlight?.dispose();
  highlight = viewer.addMesh({ ...expand(lat, null, 1.004, [f, ...nbrs]), name: "selection" });
  $("globe").dataset.selected = String(f);
  const box = $("face-info");
  box.replaceChildren(
    el("div", { id: "face-path", dataset: { face: String(f) } }, `face ${f}: ${facePath(lat, f)}`),
    ...nbrs.map((g, e) => el("div", { dataset: { edge: EDGES[e], face: String(g) } },
      `${EDGES[e].padEnd(6)} → face ${g}: ${facePath(lat, g)}`)),
  );
  if (lat.nbase === 4) {
    try {
      const rules = await getJSON(`/api/planet/path?path=${facePath(lat, f)}`, { errorBox: $("planet-error") });
      const agree = EDGES.every((e, i) => rules.neighbours[e].index === nbrs[i]);
      box.append(el("div", { class: agree ? "kit-ok" : "kit-error", id: "rules-check" },
        agree ? "three-adjacency rules (Table 3) give the same neighbours ✓"
          : "three-adjacency rules disagree with the lattice array!"));
    } catch { /* shown in the error box */ }
  }
}

function selectAt(x, y) {
  if (!globe) return;
  highlight?.setVisible(false);
  const hit = viewer.pick(x, y);
  highlight?.setVisible(true);
  if (hit && hit.mesh === globe) selectFace(hit.triangle);
}

function outputsByName(job) {
  return Object.fromEntries(job.outputs.map((o) => [o.name, o]));
}

async function loadLattice(url) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`could not load the planet (${response.status})`);
  return parseViewer(await response.arrayBuffer());
}

$("planet-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const box = $("planet-error");
  clearError(box);
  const body = readParams();
  const button = $("generate");
  button.disabled = true;
  try {
    const job = await startJob("/api/planet/build", body,
      { container: $("planet-jobs"), title: `Planet, level ${body.levels}`, errorBox: box });
    if (job.status !== "done") return;
    const out = outputsByName(job);
    stopAnimation();
    highlight?.dispose();
    highlight = null;
    lattice = await loadLattice(out["viewer.bin"].url);
    params = body;
    $("globe-panel").hidden = false;
    $("sim-panel").hidden = false;
    showGlobe(lattice, lattice.colors);
    const r = job.result;
    $("planet-facts").replaceWith(Object.assign(facts([
      ["Faces", r.faces.toLocaleString()],
      ["Vertices", r.vertices.toLocaleString()],
      ["Base", r.base],
      ["Water (by area)", `${r.water_percent.toFixed(3)} % (target ${r.water_percent_target} %)`],
      ["Sea level", r.sea_level.toFixed(5)],
      ["Elevation", `${r.elevation_min.toFixed(4)} … ${r.elevation_max.toFixed(4)}`],
      ["Face area max/min", r.uniformity.max_min_ratio.toFixed(3)],
      ["Area CV", r.uniformity.cv.toFixed(4)],
      ["Build", `${r.build_seconds.toFixed(2)} s`],
    ]), { id: "planet-facts" }));
    $("downloads").replaceChildren(...job.outputs.filter((o) => o.name !== "viewer.bin").map((o) => downloadLink(o)));
    $("render-img").src = out["render.png"].url;
    $("colormap-img").src = out["colormap.png"].url;
    $("heightmap-img").src = out["heightmap.png"].url;
    $("face-info").textContent = "No face selected.";
  } catch (err) {
    if (!box.textContent) showError(err, box);
  } finally {
    button.disabled = false;
  }
});

// -- simulation -----------------------------------------------------------------------------

function stopAnimation() {
  if (animation) clearInterval(animation.timer);
  animation = null;
  $("sim-play").disabled = true;
}

function plotTotals(totals) {
  const canvas = $("sim-plot");
  const ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height;
  ctx.clearRect(0, 0, w, h);
  const series = [[totals.prey, "#3c3"], [totals.predators, "#e33"]];
  const n = totals.time.length;
  for (const [ys, colour] of series) {
    const max = Math.max(...ys, 1e-9);
    ctx.strokeStyle = colour;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ys.forEach((y, i) => {
      const px = (i / Math.max(1, n - 1)) * (w - 10) + 5;
      const py = h - 5 - (y / max) * (h - 10);
      if (i) ctx.lineTo(px, py); else ctx.moveTo(px, py);
    });
    ctx.stroke();
  }
}

function playFrames(lat, frames, T, totals) {
  stopAnimation();
  const F = lat.F;
  animation = { frame: 0, playing: true, timer: 0 };
  const status = $("sim-status");
  const show = () => {
    const k = animation.frame;
    showGlobe(lat, frames.subarray(k * F * 3, (k + 1) * F * 3));
    $("globe").dataset.frame = String(k);
    status.textContent = `frame ${k + 1}/${T}: t = ${totals.time[k].toFixed(1)}, prey ${totals.prey[k].toFixed(0)}, predators ${totals.predators[k].toFixed(0)}`;
    animation.frame = (k + 1) % T;
  };
  show();
  animation.timer = setInterval(() => { if (animation.playing) show(); }, 180);
  const play = $("sim-play");
  play.disabled = false;
  play.textContent = "Pause";
  play.onclick = () => {
    animation.playing = !animation.playing;
    play.textContent = animation.playing ? "Pause" : "Play";
  };
}

$("sim-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const box = $("sim-error");
  clearError(box);
  if (!params) { showError("generate a planet first", box); return; }
  const body = { ...params, steps: Number($("steps").value), frames: Number($("frames").value) };
  const button = $("simulate");
  button.disabled = true;
  try {
    const job = await startJob("/api/planet/simulate", body,
      { container: $("sim-jobs"), title: "Predator–prey", errorBox: box });
    if (job.status !== "done") return;
    const out = outputsByName(job);
    const lat = await loadLattice(out["viewer.bin"].url);
    const response = await fetch(out["sim.bin"].url);
    const buffer = await response.arrayBuffer();
    const head = new DataView(buffer, 0, 12);
    const T = head.getUint32(4, true);
    const frames = new Uint8Array(buffer, 12, T * lat.F * 3);
    lattice = lat;
    plotTotals(job.result.totals);
    $("sim-downloads").replaceChildren(downloadLink(out["simulation.npz"]));
    playFrames(lat, frames, T, job.result.totals);
  } catch (err) {
    if (!box.textContent) showError(err, box);
  } finally {
    button.disabled = false;
  }
});
