// The speech pages' recording input: upload a recording (or take the sample sentence), then
// run the page's job on it. import { recordingForm, recordingJob } from "/static/kit/recording.js";
import { clearError, formatSeconds, startJob, uploadForm } from "./kit.js";

/** The recordings the studio takes (the server's AUDIO_KINDS), as a file input's `accept`. */
export const AUDIO_ACCEPT = ".wav,.flac,.ogg,audio/*";

/** "name: 2.35 s at 16000 Hz" for the studio's answer to a recording upload. */
export function describeRecording(info) {
  return `${info.name}: ${formatSeconds(info.duration)} at ${info.sample_rate} Hz`;
}

/**
 * uploadForm for a recording (WAV, FLAC or OGG; label "Recording" and button "Upload" unless
 * given): once the studio has taken it, the element `chosen` says what it is and
 * `onResult(info, file)` is called as for uploadForm.
 */
export function recordingForm({ chosen, onResult = () => {}, ...options } = {}) {
  return uploadForm({
    label: "Recording",
    accept: AUDIO_ACCEPT,
    submitLabel: "Upload",
    ...options,
    onResult: (info, file) => {
      if (chosen) chosen.textContent = describeRecording(info);
      return onResult(info, file);
    },
  });
}

/**
 * A recording form (`form`: recordingForm's options, appended to `formBox`) and two buttons:
 * `runButton` runs the job on the uploaded recording (enabled once there is one),
 * `sampleButton` on the sample sentence. A run POSTs `body(sample, upload)` (upload: the
 * recording's upload id, null for the sample) to `action`, follows the job in `jobs` under
 * `title`, and hands a finished one to `onDone(job, sample)`; both buttons are off meanwhile.
 * Refusals show in `errorBox`. `onUpload(info, file)` hears of each accepted recording.
 */
export function recordingJob({
  form, formBox, runButton, sampleButton, action, jobs, title, errorBox, body,
  onDone, onUpload = () => {},
}) {
  let upload = null;
  formBox.append(recordingForm({
    ...form,
    errorBox,
    onResult: (info, file) => {
      upload = info.upload;
      runButton.disabled = false;
      return onUpload(info, file);
    },
  }));
  async function run(sample) {
    clearError(errorBox);
    runButton.disabled = true;
    sampleButton.disabled = true;
    try {
      const done = await startJob(action, body(sample, sample ? null : upload),
        { container: jobs, title, errorBox });
      if (done.status === "done") await onDone(done, sample);
    } catch {
      // the error box shows it
    } finally {
      sampleButton.disabled = false;
      runButton.disabled = !upload;
    }
  }
  runButton.addEventListener("click", () => run(false));
  sampleButton.addEventListener("click", () => run(true));
}
