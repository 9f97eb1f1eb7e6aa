// "Face": upload or sample → animation job → 3D face clocked by the audio + timeline.
import {
  downloadLink, el, facts, fitCanvas, formatSeconds, mountLayout, showError,
} from "/static/kit/kit.js";
import { createViewer } from "/static/kit/gl/viewer.js";
import { loadGLB } from "/static/kit/gl/model.js";
import { playFromMemory } from "/static/kit/media.js";
import { recordingJob } from "/static/kit/recording.js";
import { drawJawAndAccents, drawPlayhead } from "/static/kit/timeline.js";

mountLayout("Face");
const $ = (id) => document.getElementById(id);
const errorBox = $("face-error");
let viewer = null;
let asset = null;
let view = null;

recordingJob({
  form: { action: "/api/face/upload", id: "face-file", chosen: $("face-chosen") },
  formBox: $("face-upload"),
  runButton: $("face-animate"),
  sampleButton: $("face-sample"),
  action: "/api/face/animate",
  jobs: $("face-jobs"),
  title: "Animating the face",
  errorBox,
  body: (sample, upload) => ({
    sample,
    upload,
    transcript: $("face-transcript").value || null,
    face_emphasis: Number($("face-emphasis").value),
    method: $("face-method").value,
    idle: $("face-idle").checked,
    fallback: $("face-fallback").checked,
  }),
  onDone: (job) => show(job),
});

$("face-emphasis").addEventListener("input", () => {
  $("face-emphasis-value").textContent = Number($("face-emphasis").value).toFixed(2);
});

async function show(job) {
  view = job.result;
  $("face-result").hidden = false;
  $("face-facts").replaceChildren(...facts([
    ["Recording", view.name],
    ["Duration", formatSeconds(view.duration)],
    ["Phones from", view.phones_source],
    ["Pitch accents", view.accents.length],
    ["Emphatic vowels", view.emphatic_vowels],
    ["Mouth cues", view.cues.length],
  ]).childNodes);
  const source = $("face-source");
  const recognized = String(view.phones_source).startsWith("recognition");
  source.hidden = !recognized;
  source.textContent = view.fell_back
    ? "The text did not match the recording, so the phones come from phone recognition "
      + "(rougher timing, no words). Check the text, or untick the fallback to get an error."
    : "No text given: the phones come from phone recognition, rougher than alignment to a text.";
  $("face-notes").replaceChildren(...(view.warnings ?? []).map((n) => el("li", {}, n)));
  $("face-downloads").replaceChildren(...job.outputs.map((o) => downloadLink(o)));
  const glb = job.outputs.find((o) => o.name.endsWith("-face.glb"));
  const wav = job.outputs.find((o) => o.name.endsWith("-audio.wav"));
  try {
    if (!viewer) {
      viewer = createViewer($("face-view"), { background: [0.93, 0.92, 0.9, 1] });
      viewer.onFrame(({ time }) => drawTimeline(time));
    }
    if (asset) asset.dispose();
    asset = viewer.addAsset(await loadGLB(glb.url));
    const f = view.focus;
    viewer.frameBounds(f.map((v) => v - 0.09), f.map((v) => v + 0.09));
    Object.assign(viewer.camera, { yaw: 0, pitch: 0.05 });
    await playFromMemory($("face-player"), wav.url);
    viewer.clock.attachMedia($("face-player"));
    $("face-view").dataset.ready = "1";
  } catch (err) {
    showError(`could not show the face: ${err.message ?? err}`, errorBox);
  }
  drawTimeline(0);
}

function drawTimeline(time) {
  if (!view) return;
  const { ctx, W, H, dpr } = fitCanvas($("face-timeline"));
  const d = Math.max(view.duration, 1e-3);
  const x = (t) => (t / d) * W;
  const band = H * 0.35;
  ctx.font = `${Math.round(11 * dpr)}px sans-serif`;
  ctx.textBaseline = "middle";
  view.cues.forEach((c, i) => {
    ctx.fillStyle = c.value === "X" ? "#e6e3de" : (i % 2 ? "#f3d5c8" : "#eec1b0");
    ctx.fillRect(x(c.start), 0, Math.max(1, x(c.end) - x(c.start)), band);
    if (x(c.end) - x(c.start) > 10 * dpr) {
      ctx.fillStyle = "#333";
      ctx.fillText(c.value, x(c.start) + 2 * dpr, band / 2);
    }
  });
  drawJawAndAccents(ctx, { jaw: view.jaw, accents: view.accents, x, H,
    height: H - band - 10 * dpr, lift: 4 * dpr, dpr });
  drawPlayhead(ctx, x(time), H, dpr);
}
window.addEventListener("resize", () => drawTimeline(viewer ? viewer.clock.time() : 0));
