// cgvr studio kit: layout, forms whose errors the user sees, job progress, downloads.
// Plain ES module, no build step. Every page imports it: import {...} from "/static/kit/kit.js".

/** An error the studio answered with (`status` is the HTTP status, 0 for no answer). */
export class StudioError extends Error {
  constructor(message, status = 0, body = null) {
    super(message);
    this.name = "StudioError";
    this.status = status;
    this.body = body;
  }
}

/**
 * Create an element: el("a", {href: "/", class: "x"}, "text", child). Text is never parsed as
 * HTML, so user-supplied names are safe to show. `on*` attributes with functions are listeners.
 */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs ?? {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      node.addEventListener(key.slice(2).toLowerCase(), value);
    } else if (key === "dataset") {
      Object.assign(node.dataset, value);
    } else {
      node.setAttribute(key, value === true ? "" : String(value));
    }
  }
  for (const child of children.flat()) {
    if (child === undefined || child === null || child === false) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}

/**
 * Make sure the page has the studio frame (header with the home link, main column, the shared
 * error box and the #app container), set the document title, and return those parts.
 * The server's page shell already has them; a page built from scratch gets them here.
 */
export function mountLayout(title) {
  document.title = title ? `${title} · cgvr studio` : "cgvr studio";
  let header = document.querySelector("header.kit-header");
  if (!header) {
    header = el("header", { class: "kit-header" },
      el("a", { class: "kit-home", href: "/", "aria-label": "cgvr studio home" }, "cgvr ",
        el("span", {}, "studio")),
      title ? el("span", { class: "kit-crumb" }, title) : null);
    document.body.prepend(header);
  }
  let main = document.querySelector("main");
  if (!main) {
    main = el("main", { id: "main", class: "kit-main" });
    document.body.append(main);
  }
  if (title && !main.querySelector("h1")) main.prepend(el("h1", {}, title));
  let errorBox = document.getElementById("kit-error");
  if (!errorBox) {
    errorBox = el("div", { id: "kit-error", class: "kit-error", role: "alert", hidden: true });
    const h1 = main.querySelector("h1");
    if (h1) h1.after(errorBox);
    else main.prepend(errorBox);
  }
  let app = document.getElementById("app");
  if (!app) {
    app = el("div", { id: "app" });
    main.append(app);
  }
  return { header, main, app, errorBox };
}

function defaultErrorBox() {
  return document.getElementById("kit-error") ?? mountLayout(document.title).errorBox;
}

/** Show `message` in the error box (role="alert", so screen readers announce it). */
export function showError(message, box = defaultErrorBox()) {
  const text = message instanceof Error ? message.message : String(message);
  box.textContent = text;
  box.hidden = false;
  box.scrollIntoView?.({ block: "nearest" });
  return box;
}

/** Hide the error box again (call before a new attempt). */
export function clearError(box = defaultErrorBox()) {
  box.textContent = "";
  box.hidden = true;
}

async function answer(response) {
  const type = response.headers.get("content-type") ?? "";
  let body = null;
  if (type.includes("application/json")) {
    try {
      body = await response.json();
    } catch {
      body = null;
    }
  }
  if (response.ok) return body ?? {};
  const message = body?.error ?? `the studio answered ${response.status} ${response.statusText}`;
  throw new StudioError(message, response.status, body);
}

async function request(url, init, { errorBox, quiet = false } = {}) {
  let response;
  try {
    response = await fetch(url, init);
  } catch (err) {
    const e = new StudioError(
      "could not reach the studio (is `cgvr studio` still running? was the file larger than " +
        "the upload limit?)", 0);
    if (!quiet) showError(e, errorBox);
    throw e;
  }
  try {
    return await answer(response);
  } catch (err) {
    if (!quiet) showError(err, errorBox);
    throw err;
  }
}

/** GET JSON; a 4xx/5xx shows its {"error"} in the error box and throws StudioError. */
export function getJSON(url, options = {}) {
  return request(url, { headers: { accept: "application/json" } }, options);
}

/** POST a FormData (uploads); errors are shown in the error box and thrown as StudioError. */
export function postForm(url, formData, options = {}) {
  return request(url, { method: "POST", body: formData, headers: { accept: "application/json" } },
    options);
}

/** POST a JSON body; errors as for postForm. */
export function postJSON(url, data = {}, options = {}) {
  return request(url, {
    method: "POST",
    body: JSON.stringify(data),
    headers: { "content-type": "application/json", accept: "application/json" },
  }, options);
}

let limits = null;
/** The studio's limits ({max_upload_bytes, ...}) from /api/health, fetched once. */
export async function studioLimits() {
  limits ??= getJSON("/api/health", { quiet: true }).catch(() => ({}));
  return limits;
}

/** "1.5 MiB" */
export function formatBytes(n) {
  if (!Number.isFinite(n)) return "?";
  const units = ["bytes", "KiB", "MiB", "GiB"];
  let i = 0;
  while (n >= 1024 && i < units.length - 1) {
    n /= 1024;
    i += 1;
  }
  return i === 0 ? `${n} bytes` : `${n.toFixed(1)} ${units[i]}`;
}

/** "1:02.35" for 62.35 s */
export function formatSeconds(s) {
  if (!Number.isFinite(s)) return "?";
  const m = Math.floor(s / 60);
  const rest = (s - 60 * m).toFixed(2).padStart(5, "0");
  return m ? `${m}:${rest}` : `${(s).toFixed(2)} s`;
}

/**
 * A file-upload form: label, file input, submit button. On submit the chosen file is checked
 * against the studio's size limit, posted as multipart field `field` (plus `fields`), and
 * `onResult(json, file)` is called with the answer. Errors appear in `errorBox`, by default a
 * box of the form's own just below it (so the message shows where the user is looking).
 * Returns the <form>; the caller puts it where it wants.
 */
export function uploadForm({
  action,
  label = "File",
  accept = "",
  field = "file",
  fields = {},
  submitLabel = "Upload",
  hint = "",
  id,
  onResult = () => {},
  errorBox,
} = {}) {
  const inputId = id ?? `kit-file-${Math.random().toString(36).slice(2, 8)}`;
  const input = el("input", { type: "file", id: inputId, name: field, accept, required: true });
  const button = el("button", { type: "submit" }, submitLabel);
  const status = el("span", { class: "kit-hint", "aria-live": "polite" });
  const ownBox = errorBox ? null : el("div", { class: "kit-error", role: "alert", hidden: true });
  errorBox ??= ownBox;
  const form = el("form", { class: "kit-form", action, method: "post",
    enctype: "multipart/form-data" },
    el("div", { class: "kit-field" }, el("label", { for: inputId }, label), input),
    button, status,
    hint ? el("p", { class: "kit-hint" }, hint) : null,
    ownBox);
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearError(errorBox);
    const file = input.files?.[0];
    if (!file) {
      showError("choose a file first", errorBox);
      return;
    }
    const { max_upload_bytes: max } = await studioLimits();
    if (max && file.size > max) {
      showError(`'${file.name}' is ${formatBytes(file.size)}, more than the studio's upload ` +
        `limit of ${formatBytes(max)}; use a smaller file, or start the studio with a higher limit`,
        errorBox);
      return;
    }
    const data = new FormData();
    data.append(field, file, file.name);
    for (const [k, v] of Object.entries(fields)) data.append(k, v);
    button.disabled = true;
    status.textContent = `uploading ${file.name}…`;
    try {
      const result = await postForm(action, data, { errorBox });
      status.textContent = "";
      await onResult(result, file);
    } catch (err) {
      status.textContent = "";
      if (!(err instanceof StudioError)) showError(err, errorBox);
    } finally {
      button.disabled = false;
    }
  });
  return form;
}

const TERMINAL = new Set(["done", "failed", "cancelled"]);

/**
 * Follow job `jobId` (server-sent events) in a panel with a <progress>, its message and a
 * Cancel button, appended to `container`. Resolves with the final job JSON, whatever its
 * status; a failed job's error is shown in `errorBox` (by default, in the panel itself).
 */
export function runJob(jobId, { container, onProgress, title = "Working", errorBox } = {}) {
  const target = container ?? document.getElementById("app") ?? document.body;
  const bar = el("progress", { max: "1", "aria-label": title });
  const message = el("span", { class: "kit-job-message", "aria-live": "polite" }, "waiting…");
  const cancel = el("button", { type: "button", class: "kit-secondary" }, "Cancel");
  const ownBox = errorBox ? null : el("div", { class: "kit-error", role: "alert", hidden: true });
  errorBox ??= ownBox;
  const panel = el("div", { class: "kit-job", dataset: { job: jobId, status: "queued" } },
    el("span", { class: "kit-job-title" }, title), bar, cancel, message, ownBox);
  target.append(panel);
  const base = `/api/jobs/${encodeURIComponent(jobId)}`;

  return new Promise((resolve) => {
    let settled = false;
    const source = new EventSource(`${base}/events`);
    const update = (job) => {
      panel.dataset.status = job.status;
      if (job.status !== "queued") bar.value = job.progress;
      message.textContent = job.message || job.status;
      onProgress?.(job);
    };
    let closer = 0;
    const finish = (job) => {
      if (settled) return;
      settled = true;
      // The server ends the stream right after "end"; closing when it has (the "error"
      // below) rather than now avoids aborting a request still in flight.
      closer = setTimeout(() => source.close(), 2000);
      update(job);
      cancel.remove();
      if (job.status === "done") bar.value = 1;
      if (job.status === "failed") {
        message.textContent = "failed";
        showError(job.error ?? "the job failed", errorBox);
      }
      resolve(job);
    };
    source.addEventListener("progress", (e) => update(JSON.parse(e.data)));
    source.addEventListener("end", (e) => finish(JSON.parse(e.data)));
    source.addEventListener("gone", (e) => {
      finish({ id: jobId, status: "failed", progress: 0, outputs: [],
        error: JSON.parse(e.data).error });
    });
    source.addEventListener("error", async () => {
      if (settled) {
        clearTimeout(closer);
        source.close(); // the stream ended after "end": no reconnection
        return;
      }
      if (source.readyState !== EventSource.CLOSED) return; // CONNECTING: it retries
      try {
        const job = await getJSON(base, { quiet: true });
        if (TERMINAL.has(job.status)) finish(job);
        else finish({ ...job, status: "failed", error: "lost the connection to the job" });
      } catch (err) {
        finish({ id: jobId, status: "failed", progress: 0, outputs: [], error: err.message });
      }
    });
    cancel.addEventListener("click", async () => {
      cancel.disabled = true;
      message.textContent = "cancelling…";
      try {
        await postJSON(`${base}/cancel`, {}, { errorBox });
      } catch {
        cancel.disabled = false;
      }
    });
  });
}

/**
 * Start a job with a POST of `body` to `url` (the studio answers {job: id}) and follow it in
 * `container`, emptied first so it shows this job's panel only. Resolves with the final job
 * JSON as runJob does. A refused request is shown in `errorBox` and thrown (StudioError); a
 * failed job's error goes to `jobErrorBox` (by default, the job's own panel).
 */
export async function startJob(url, body, { container, title, errorBox, jobErrorBox } = {}) {
  const { job } = await postJSON(url, body, { errorBox });
  container.replaceChildren();
  return runJob(job, { container, title, errorBox: jobErrorBox });
}

/** A download link for a job output ({name, url, size}). */
export function downloadLink(output, label) {
  const text = label ?? `Download ${output.name}`;
  const size = Number.isFinite(output.size) ? ` (${formatBytes(output.size)})` : "";
  return el("a", { class: "kit-button", href: output.url, download: output.name }, text + size);
}

/** A <dl> of facts: facts([["Joints", 31], ["Frames", 1200]]). */
export function facts(rows) {
  return el("dl", { class: "kit-facts" },
    rows.flatMap(([k, v]) => [el("dt", {}, k), el("dd", {}, v)]));
}

/**
 * Size `canvas`' backing store to its CSS box times the device pixel ratio (at least 1 x 1)
 * so drawings stay sharp, and return {ctx, W, H, dpr}: its 2-D context, cleared, and the size
 * in device pixels.
 */
export function fitCanvas(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const W = Math.max(1, Math.round(canvas.clientWidth * dpr));
  const H = Math.max(1, Math.round(canvas.clientHeight * dpr));
  if (canvas.width !== W) canvas.width = W;
  if (canvas.height !== H) canvas.height = H;
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, W, H);
  return { ctx, W, H, dpr };
}

/**
 * Draw a waveform on a 2-D canvas from per-column peaks {min: [...], max: [...]} in [-1, 1],
 * sized to the canvas' CSS width and the device pixel ratio. `playhead` (0..1) draws a line.
 */
export function drawWaveform(canvas, peaks, { playhead = null } = {}) {
  const dpr = window.devicePixelRatio || 1;
  const width = Math.max(1, Math.round((canvas.clientWidth || canvas.width) * dpr));
  const height = Math.max(1, Math.round((canvas.clientHeight || canvas.height) * dpr));
  if (canvas.width !== width) canvas.width = width;
  if (canvas.height !== height) canvas.height = height;
  const ctx = canvas.getContext("2d");
  const style = getComputedStyle(canvas);
  const accent = style.getPropertyValue("--accent").trim() || "#2f5bd3";
  const muted = style.getPropertyValue("--muted").trim() || "#888";
  ctx.clearRect(0, 0, width, height);
  const mid = height / 2;
  ctx.fillStyle = muted;
  ctx.fillRect(0, Math.floor(mid), width, Math.max(1, Math.round(dpr)));
  const n = peaks.max.length;
  ctx.fillStyle = accent;
  for (let x = 0; x < width; x += 1) {
    const i = Math.min(n - 1, Math.floor((x / width) * n));
    const top = mid - peaks.max[i] * mid * 0.95;
    const bottom = mid - peaks.min[i] * mid * 0.95;
    ctx.fillRect(x, top, 1, Math.max(1, bottom - top));
  }
  if (playhead !== null && Number.isFinite(playhead)) {
    ctx.fillStyle = style.getPropertyValue("--danger").trim() || "#c00";
    ctx.fillRect(Math.round(playhead * width), 0, Math.max(1, Math.round(2 * dpr)), height);
  }
}
