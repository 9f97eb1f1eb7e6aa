// "BodySpeech": the paper's animator's tool — New profile, Load profile, Synthesis, Player.
import {
  clearError,
  downloadLink,
  el,
  facts,
  fitCanvas,
  formatSeconds,
  getJSON,
  mountLayout,
  postJSON,
  showError,
  startJob,
  uploadForm,
} from "/static/kit/kit.js";
import { createViewer } from "/static/kit/gl/viewer.js";
import { loadGLB } from "/static/kit/gl/model.js";
import { playFromMemory } from "/static/kit/media.js";
import { recordingForm } from "/static/kit/recording.js";
import { drawJawAndAccents, drawPlayhead } from "/static/kit/timeline.js";

mountLayout("BodySpeech");
const $ = (id) => document.getElementById(id);
const errorBox = $("bs-error");
const API = "/api/bodyspeech";

const state = {
  setup: null,
  visemes: null, // the viseme profile document being edited
  bvh: [], // uploaded databases: {upload, name, annotation}
  graphJob: null,
  profile: "default",
  audioUpload: null,
  generations: new Map(), // job id -> finished job
  current: null, // the job shown in the player
};

// ------------------------------------------------------------------------------- tabs
const TABS = ["new", "load", "synth", "player"];
function showTab(name) {
  for (const t of TABS) {
    const on = t === name;
    $(`bs-tab-${t}`).setAttribute("aria-selected", String(on));
    $(`bs-panel-${t}`).hidden = !on;
  }
  if (name === "player") ensureViewer();
  if (name === "load") refreshProfiles();
}
for (const t of TABS) $(`bs-tab-${t}`).addEventListener("click", () => showTab(t));

function bindOutput(input, output, digits = 2) {
  const show = () => { $(output).textContent = Number($(input).value).toFixed(digits); };
  $(input).addEventListener("input", show);
  show();
}
bindOutput("bs-threshold", "bs-threshold-value");
bindOutput("bs-strength", "bs-strength-value");
bindOutput("bs-gap", "bs-gap-value");
bindOutput("bs-gesture", "bs-gesture-value");
bindOutput("bs-face", "bs-face-value");

function setProfile(name) {
  state.profile = name;
  $("bs-current-profile").textContent = name;
}

// ------------------------------------------------------------------------------- setup
async function init() {
  try {
    state.setup = await getJSON(`${API}/setup`);
  } catch (err) {
    showError(`could not load the page's setup: ${err.message ?? err}`, errorBox);
    return;
  }
  const s = state.setup;
  state.visemes = structuredClone(s.visemes);
  if (s.gesture_error) showError(`gestures are unavailable: ${s.gesture_error}`, errorBox);
  $("bs-db-list").replaceChildren(...s.databases.map((db, i) => el("label", { class: "bs-check" },
    el("input", { type: "checkbox", value: db.name, checked: i < 2, class: "bs-db" }),
    ` ${db.name} (${db.seconds} s, ${db.phrases} gestural phrases)`)));
  $("bs-joint-grid").replaceChildren(...s.joints.map((j) => el("label", { class: "bs-joint" },
    el("span", {}, j),
    el("input", { type: "number", min: 0, max: 10, step: 0.05, value: s.joint_weights[j] ?? 0,
      "data-joint": j, "aria-label": `weight of ${j}` }))));
  if (s.threshold !== null) {
    $("bs-threshold").value = s.threshold;
    $("bs-threshold").dispatchEvent(new Event("input"));
  }
  $("bs-strength").value = s.params.strength_threshold;
  $("bs-gap").value = s.params.min_gap;
  for (const id of ["bs-strength", "bs-gap"]) $(id).dispatchEvent(new Event("input"));
  $("bs-viseme").replaceChildren(...s.categories.map((c, i) => el("option", { value: c },
    `${i}: /${c.replaceAll("_", "/, /")}/`)));
  $("bs-viseme").value = s.categories[1];
  renderShapeSliders();
  await refreshGenerations();
}

// ------------------------------------------------------------------------------- databases
$("bs-bvh-upload").append(uploadForm({
  action: `${API}/bvh`,
  label: "Your motion database (BVH)",
  accept: ".bvh",
  id: "bs-bvh-file",
  submitLabel: "Add BVH",
  errorBox,
  onResult: (info) => {
    state.bvh.push({ upload: info.upload, name: info.name, annotation: null, info });
    renderBvhList();
  },
}));
$("bs-ann-upload").append(uploadForm({
  action: `${API}/annotation`,
  label: "Its annotation (optional: DB.gestures.json or .csv; without it gestures are found automatically)",
  accept: ".json,.csv",
  id: "bs-ann-file",
  submitLabel: "Attach to the last BVH",
  errorBox,
  onResult: (info) => {
    const last = state.bvh[state.bvh.length - 1];
    if (!last) { showError("add a BVH first, then its annotation", errorBox); return; }
    last.annotation = info.upload;
    last.annotationName = info.name;
    renderBvhList();
  },
}));
function renderBvhList() {
  $("bs-bvh-list").replaceChildren(...state.bvh.map((b, i) => el("li", {},
    el("label", { class: "bs-check" }, el("input", { type: "checkbox", checked: true, class: "bs-bvh",
      "data-index": i }), ` ${b.name}: ${b.info.frames} frames, ${b.info.joints} joints`),
    b.annotation ? ` + ${b.annotationName}` : " (automatic annotation)")));
}

$("bs-build").addEventListener("click", async () => {
  clearError(errorBox);
  const weights = {};
  for (const inp of document.querySelectorAll("#bs-joint-grid input")) {
    weights[inp.dataset.joint] = Number(inp.value);
  }
  const body = {
    databases: [...document.querySelectorAll(".bs-db:checked")].map((c) => c.value),
    bvh: [...document.querySelectorAll(".bs-bvh:checked")].map((c) => {
      const b = state.bvh[Number(c.dataset.index)];
      return { upload: b.upload, annotation: b.annotation };
    }),
    threshold: Number($("bs-threshold").value),
    joint_weights: weights,
  };
  $("bs-build").disabled = true;
  try {
    const done = await startJob(`${API}/graph`, body,
      { container: $("bs-graph-jobs"), title: "Building the graph", errorBox });
    if (done.status === "done") {
      state.graphJob = done.id;
      const r = done.result.report;
      $("bs-graph-result").hidden = false;
      $("bs-graph-facts").replaceChildren(...facts([
        ["Initial GPs", r.gps_initial], ["Final GPs", r.gps_final],
        ["Initial edges", r.edges_initial], ["Final edges", r.edges_final],
        ["Branching factor", Number(r.branching_factor).toFixed(2)],
        ["Threshold s₀", r.threshold], ["Sources", (done.result.sources ?? []).join(", ")],
      ]).childNodes);
      const png = done.outputs.find((o) => o.name === "graph.png");
      $("bs-graph-img").src = `${png.url}?v=${done.id}`;
    }
  } catch {
    // shown in the error box
  } finally {
    $("bs-build").disabled = false;
  }
});

// ------------------------------------------------------------------------------- visemes
function currentViseme() {
  const cat = $("bs-viseme").value;
  const idx = state.setup.categories.indexOf(cat);
  const vowel = state.setup.vowel_categories.includes(idx);
  $("bs-form").disabled = !vowel;
  const form = vowel ? $("bs-form").value : "neutral";
  const forms = state.visemes.visemes[cat] ?? (state.visemes.visemes[cat] = { neutral: {} });
  if (!forms[form]) forms[form] = { ...(forms.neutral ?? {}) };
  return forms[form];
}
function renderShapeSliders() {
  const weights = currentViseme();
  $("bs-shape-sliders").replaceChildren(...state.visemes.blendshapes.map((shape) => {
    const out = el("output", {}, Number(weights[shape] ?? 0).toFixed(2));
    const input = el("input", { type: "range", min: 0, max: 1, step: 0.01, value: weights[shape] ?? 0,
      "data-shape": shape, "aria-label": shape });
    input.addEventListener("input", () => {
      const v = Number(input.value);
      const w = currentViseme();
      if (v > 0) w[shape] = v; else delete w[shape];
      out.textContent = v.toFixed(2);
      previewMouth();
    });
    return el("label", { class: "bs-shape" }, el("span", {}, shape), input, out);
  }));
  previewMouth();
}
$("bs-viseme").addEventListener("change", renderShapeSliders);
$("bs-form").addEventListener("change", renderShapeSliders);
$("bs-visemes-reset").addEventListener("click", () => {
  state.visemes = structuredClone(state.setup.visemes);
  renderShapeSliders();
});

let previewTimer = 0;
let previewSeq = 0;
let mouthUrl = null;
function previewMouth() {
  clearTimeout(previewTimer);
  previewTimer = setTimeout(async () => {
    const seq = ++previewSeq;
    const res = await fetch(`${API}/mouth.png`, {
      method: "POST",
      headers: { "content-type": "application/json" },
      body: JSON.stringify({ weights: currentViseme(), size: 220 }),
    });
    if (!res.ok) {
      showError((await res.json()).error ?? `preview failed (${res.status})`, errorBox);
      return;
    }
    const blob = await res.blob();
    if (seq !== previewSeq) return; // a newer preview is on its way
    if (mouthUrl) URL.revokeObjectURL(mouthUrl);
    mouthUrl = URL.createObjectURL(blob);
    $("bs-mouth").src = mouthUrl;
    $("bs-mouth").dataset.seq = String(seq);
  }, 120);
}

$("bs-save").addEventListener("click", async () => {
  clearError(errorBox);
  $("bs-save").disabled = true;
  try {
    const saved = await postJSON(`${API}/profiles`, {
      name: $("bs-name").value.trim(), graph_job: state.graphJob, visemes: state.visemes,
    }, { errorBox });
    setProfile(saved.name);
    $("bs-save-status").textContent =
      `saved ${saved.name} (revision ${saved.revision}, ${saved.gesture} gesture graph)`;
  } catch {
    // shown in the error box
  } finally {
    $("bs-save").disabled = false;
  }
});

// ------------------------------------------------------------------------------- load profile
async function refreshProfiles() {
  try {
    const { profiles } = await getJSON(`${API}/profiles`);
    const sel = $("bs-profiles");
    const keep = sel.value || state.profile;
    sel.replaceChildren(...profiles.map((p) => el("option", { value: p.name, disabled: Boolean(p.error) },
      p.error ? `${p.name} — unreadable: ${p.error}`
        : `${p.name}${p.builtin ? " (embedded)" : ""} — rev ${p.revision}, ${p.gesture} graph`)));
    if ([...sel.options].some((o) => o.value === keep)) sel.value = keep;
  } catch (err) {
    showError(err, errorBox);
  }
}
$("bs-refresh").addEventListener("click", refreshProfiles);
$("bs-load").addEventListener("click", async () => {
  clearError(errorBox);
  const name = $("bs-profiles").value;
  if (!name) { showError("pick a profile first", errorBox); return; }
  try {
    const p = await getJSON(`${API}/profiles/${encodeURIComponent(name)}`);
    setProfile(p.name);
    state.visemes = structuredClone(p.visemes);
    $("bs-name").value = p.name === "default" ? "Graph1" : p.name;
    state.graphJob = null;
    renderShapeSliders();
    const r = p.graph_report ?? {};
    $("bs-profile-facts").replaceChildren(...facts([
      ["Profile", p.name], ["Revision", p.revision], ["Saved", p.saved_at ?? "embedded"],
      ["Gesture graph", p.gesture], ["Final GPs", r.gps_final ?? "—"],
      ["Branching factor", r.branching_factor ?? "—"], ["Notes", (p.notes ?? []).join("; ") || "—"],
    ]).childNodes);
    const a = $("bs-profile-download");
    a.hidden = p.name === "default";
    a.href = `${API}/profiles/${encodeURIComponent(p.name)}/file`;
  } catch {
    // shown in the error box
  }
});
$("bs-import").append(uploadForm({
  action: `${API}/profiles/import`,
  label: "Import a profile (.bsprofile, or an older viseme JSON / .gmg)",
  accept: ".bsprofile,.json,.gmg,.zip",
  id: "bs-import-file",
  submitLabel: "Import",
  errorBox,
  onResult: async (p) => {
    await refreshProfiles();
    $("bs-profiles").value = p.name;
  },
}));

// ------------------------------------------------------------------------------- synthesis
$("bs-audio-upload").append(recordingForm({
  action: `${API}/audio`,
  label: "Recording (WAV, FLAC or OGG)",
  id: "bs-audio-file",
  chosen: $("bs-chosen"),
  errorBox,
  onResult: (info) => {
    state.audioUpload = info.upload;
  },
}));
$("bs-use-sample").addEventListener("click", () => {
  state.audioUpload = null;
  $("bs-chosen").textContent = "No recording chosen: the sample sentence is used.";
});

$("bs-generate").addEventListener("click", async () => {
  clearError(errorBox);
  $("bs-generate").disabled = true;
  const body = {
    sample: !state.audioUpload,
    upload: state.audioUpload,
    transcript: $("bs-transcript").value || null,
    profile: state.profile,
    strength_threshold: Number($("bs-strength").value),
    min_gap: Number($("bs-gap").value),
    gesture_emphasis: Number($("bs-gesture").value),
    face_emphasis: Number($("bs-face").value),
    seed: Number($("bs-seed").value) || 0,
    fallback: $("bs-fallback").checked,
  };
  try {
    const done = await startJob(`${API}/generate`, body,
      { container: $("bs-gen-jobs"), title: "Generating", errorBox });
    if (done.status === "done") {
      showSynthesis(done);
      await refreshGenerations(done.id);
      await play(done);
    }
  } catch {
    // shown in the error box
  } finally {
    $("bs-generate").disabled = false;
  }
});

function showSynthesis(job) {
  const r = job.result;
  $("bs-synth-result").hidden = false;
  $("bs-synth-facts").replaceChildren(...facts([
    ["Recording", r.name], ["Duration", formatSeconds(r.duration)], ["Profile", r.profile],
    ["Pitch accents", r.accents.length], ["Gestures placed", r.gestures.length],
    ["Accents without a gesture", r.skipped.length], ["Emphatic vowels", r.emphatic_vowels],
    ["Phones from", r.phones_source],
    ["Time", Object.entries(r.timings).map(([k, v]) => `${k} ${v.toFixed(2)} s`).join(", ")],
  ]).childNodes);
  $("bs-notes").replaceChildren(...(r.warnings ?? []).map((n) => el("li", {}, n)));
  const png = job.outputs.find((o) => o.name.endsWith("-timeline.png"));
  $("bs-plot").src = png.url;
}

// ------------------------------------------------------------------------------- player
async function refreshGenerations(select) {
  try {
    const { generations } = await getJSON(`${API}/generations`);
    const sel = $("bs-generations");
    sel.replaceChildren(...generations.map((g) => el("option", { value: g.job },
      `${new Date(g.created * 1000).toLocaleTimeString()} — ${g.name}, profile ${g.profile}, ` +
      `gesture ${g.params.gesture_emphasis}, face ${g.params.face_emphasis}`)));
    if (select) sel.value = select;
  } catch (err) {
    showError(err, errorBox);
  }
}
$("bs-generations").addEventListener("change", async () => {
  const id = $("bs-generations").value;
  try {
    const job = await getJSON(`/api/jobs/${id}`);
    showSynthesis(job);
    await play(job);
  } catch (err) {
    showError(`that generation is gone: ${err.message ?? err}`, errorBox);
  }
});

let viewer = null;
let ctl = null;
let glbAsset = null;
function ensureViewer() {
  if (viewer) return viewer;
  viewer = createViewer($("bs-view"), { background: [0.93, 0.92, 0.9, 1] });
  viewer.onFrame(({ time }) => {
    const d = state.current?.result.duration ?? 0;
    if (d > 0 && !scrubbing) $("bs-scrub").value = String(Math.min(1, time / d));
    $("bs-time").textContent = `${time.toFixed(2)} s`;
    drawTimeline(time);
  });
  return viewer;
}

async function play(job) {
  state.current = job;
  const glb = job.outputs.find((o) => o.name.endsWith(".glb"));
  const wav = job.outputs.find((o) => o.name.endsWith(".wav"));
  $("bs-downloads").replaceChildren(...job.outputs.map((o) => downloadLink(o)));
  $("bs-view").dataset.ready = "0";
  const wasHidden = $("bs-panel-player").hidden;
  $("bs-panel-player").hidden = false; // the canvas needs its size to frame the avatar
  try {
    ensureViewer();
    if (ctl) ctl.dispose();
    glbAsset = await loadGLB(glb.url);
    ctl = viewer.addAsset(glbAsset);
    const f = job.result.focus;
    // the upper body, where the gestures are (the feet stay on the floor)
    viewer.frameBounds([f[0] - 0.45, f[1] - 0.75, f[2] - 0.25], [f[0] + 0.45, f[1] + 0.2, f[2] + 0.25]);
    Object.assign(viewer.camera, { yaw: 0.3, pitch: 0.1 });
    const audio = $("bs-audio");
    await playFromMemory(audio, wav.url);
    viewer.clock.attachMedia(audio);
    $("bs-view").dataset.ready = "1";
    $("bs-view").dataset.job = job.id;
  } catch (err) {
    showError(`could not show the animation: ${err.message ?? err}`, errorBox);
  } finally {
    if (wasHidden && $("bs-tab-player").getAttribute("aria-selected") !== "true") {
      $("bs-panel-player").hidden = true;
    }
  }
}

$("bs-play").addEventListener("click", () => {
  const audio = $("bs-audio");
  if (!audio.src) { showError("generate an animation first (Synthesis tab)", errorBox); return; }
  if (audio.paused) audio.play().catch((err) => showError(err, errorBox));
  else audio.pause();
});
$("bs-audio").addEventListener("play", () => { $("bs-play").textContent = "Pause"; });
$("bs-audio").addEventListener("pause", () => { $("bs-play").textContent = "Play"; });
let scrubbing = false;
$("bs-scrub").addEventListener("input", () => {
  scrubbing = true;
  const d = state.current?.result.duration ?? 0;
  $("bs-audio").currentTime = Number($("bs-scrub").value) * d;
});
$("bs-scrub").addEventListener("change", () => { scrubbing = false; });
$("bs-skeleton").addEventListener("change", () => {
  ensureViewer().setShowSkeleton($("bs-skeleton").checked);
});

function drawTimeline(time) {
  const r = state.current?.result;
  const canvas = $("bs-timeline");
  if (!r || !canvas.clientWidth) return;
  const { ctx, W, H, dpr } = fitCanvas(canvas);
  const d = Math.max(r.duration, 1e-3);
  const x = (t) => (t / d) * W;
  const band = H * 0.4;
  r.gestures.forEach((g, i) => {
    ctx.fillStyle = g.case === "only_stroke" ? "#f0b067" : "#b59ad6";
    const y = (i % 2) * (band / 2);
    ctx.fillRect(x(g.start_time), y, Math.max(2, x(g.end_time) - x(g.start_time)), band / 2 - 2);
    ctx.fillStyle = "#4b2e83";
    ctx.fillRect(x(g.apex_time) - dpr, y, 2 * dpr, band / 2 - 2);
  });
  drawJawAndAccents(ctx, { jaw: r.jaw, accents: r.accents, x, H,
    height: H - band - 6 * dpr, lift: 2 * dpr, dpr });
  drawPlayhead(ctx, x(time), H, dpr);
}

// For tests and scripts: the player's pose at its clock, read in one go.
window.bodyspeech = {
  get job() { return state.current?.id ?? null; },
  poseNow() {
    if (!viewer || !glbAsset) return null;
    const t = viewer.clock.time();
    return { t, joints: glbAsset.jointWorlds(t).map((m) => Array.from(m)) };
  },
  poseAt(t) { return glbAsset ? glbAsset.jointWorlds(t).map((m) => Array.from(m)) : null; },
};

showTab("synth");
init();
