// Play a job's audio (or video) from memory in an <audio>/<video> element.
//
// A media element streams its src and may abort a request half-read when it seeks or starts
// again; a file fetched whole first and played from an object URL is never cut off that way.
// Each element remembers the object URL it was given, so the previous one is revoked when it
// gets a new one.
// import { playFromMemory, showBlob } from "/static/kit/media.js";

const shown = new WeakMap(); // element -> its current object URL

/** Give `media` the Blob (or File) `blob` as its source, revoking the URL it showed before. */
export function showBlob(media, blob) {
  const old = shown.get(media);
  if (old) URL.revokeObjectURL(old);
  const url = URL.createObjectURL(blob);
  shown.set(media, url);
  media.src = url;
  return url;
}

/** Fetch `url` whole, then play it from memory in `media` (see above). Resolves once set. */
export async function playFromMemory(media, url) {
  const blob = await (await fetch(url)).blob();
  return showBlob(media, blob);
}
