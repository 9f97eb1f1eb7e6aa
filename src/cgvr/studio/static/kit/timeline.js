// Speech-animation timelines on a 2-D canvas (the Face and BodySpeech players): the jaw
// opening over time, the pitch accents that drive it, and the playhead.
// import { drawJawAndAccents, drawPlayhead } from "/static/kit/timeline.js";

/**
 * The lower band of a timeline: the jaw opening (`jaw` = {times, values} in 0..1) as a blue
 * curve `lift` device pixels above the bottom, and the pitch accents ({time, strength}) as red
 * bars rising from the bottom. `height` is the band's height at value 1; `x(t)` maps seconds to
 * device pixels; `H` is the canvas height.
 */
export function drawJawAndAccents(ctx, { jaw, accents, x, H, height, lift, dpr }) {
  ctx.strokeStyle = "#2f6fb0";
  ctx.lineWidth = 1.5 * dpr;
  ctx.beginPath();
  jaw.times.forEach((t, i) => {
    const y = H - lift - jaw.values[i] * height;
    if (i) ctx.lineTo(x(t), y); else ctx.moveTo(x(t), y);
  });
  ctx.stroke();
  ctx.fillStyle = "#c0392b";
  accents.forEach((a) => {
    const h = a.strength * height;
    ctx.fillRect(x(a.time) - dpr, H - h, 2 * dpr, h);
  });
}

/** The playhead: a thin dark vertical line at device-pixel `at`, the canvas' full height. */
export function drawPlayhead(ctx, at, H, dpr) {
  ctx.strokeStyle = "#111";
  ctx.lineWidth = dpr;
  ctx.beginPath();
  ctx.moveTo(at, 0);
  ctx.lineTo(at, H);
  ctx.stroke();
}
