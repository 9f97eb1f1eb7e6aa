"""Chroma key benchmark: matte quality vs FFmpeg's chromakey at its best, speed vs FFmpeg's
chain in the same run, and the real-size scale error.

    uv run python benchmarks/chromakey.py            # table
    uv run python benchmarks/chromakey.py --json     # the same rows as one JSON list
    uv run python benchmarks/chromakey.py --quick    # small sizes (what the tests run)

Quality: green-screen frames made from known-alpha foregrounds (PyMatting's lemur from
../shared/data when present, and the generated visitor), with uneven light, spill, sensor noise
and JPEG; SAD, MSE and gradient error (alphamatting.com definitions) of our automatic matte
against FFmpeg ``chromakey`` + ``despill`` given the true sheet colour and its best
similarity/blend from a sweep, per image and per metric. Ratio = FFmpeg / ours (> 1: ours is
better). "fixed threshold" is FFmpeg at one setting tuned on the plain visitor, applied to the
harder frames (what a fixed key does to a visitor holding something green-ish).

Speed: key + despill + composite over a background, frames per second at 720p and 1080p, on
this machine's cores; FFmpeg runs ``chromakey,despill`` + ``overlay`` on the same frame, in
rounds alternating with ours (best round of each: the machine may be shared). The CPU time a
frame (process time of all our threads; FFmpeg's from the OS's child accounting, including
its start-up, spread over the frames) is the load-independent figure: on a shared machine the
wall-clock rate of both falls with the load, their CPU cost does not.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from cgvr.chromakey import synth
from cgvr.chromakey.catalogue import load_artwork
from cgvr.chromakey.keyer import Keyer, KeySettings, key_frame
from cgvr.chromakey.quality import ffmpeg_best, ffmpeg_chromakey, ffmpeg_exe, scores
from cgvr.chromakey.realsize import place_visitor

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _lemur() -> tuple[np.ndarray, np.ndarray] | None:
    d = SHARED / "vision" / "matting_pymatting"
    if not (d / "lemur_alpha.png").is_file():
        return None
    from PIL import Image

    fg = np.asarray(Image.open(d / "lemur_foreground.png").convert("RGB"))
    alpha = np.asarray(Image.open(d / "lemur_alpha.png").convert("L"), np.float32) / 255
    return fg, alpha


def cases(quick: bool = False) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """name → (green-screen frame, true alpha)."""
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    w, h = (320, 200) if quick else (640, 400)
    v = synth.draw_visitor(w, h, seed=1)
    out["visitor"] = (synth.green_screen(v.rgb, v.alpha, seed=1), v.alpha)
    v = synth.draw_visitor(w, h, greenish=True, seed=2)
    out["visitor, green-ish scarf and bag"] = (synth.green_screen(v.rgb, v.alpha, seed=2), v.alpha)
    v = synth.draw_visitor(w, h, seed=3)
    out["visitor, dim uneven light"] = (
        synth.green_screen(v.rgb, v.alpha, lighting=0.55, noise=4, seed=3),
        v.alpha,
    )
    v = synth.draw_visitor(w, h, seed=1)
    out["visitor, JPEG quality 70"] = (synth.green_screen(v.rgb, v.alpha, seed=1, jpeg=70), v.alpha)
    if not quick:
        v = synth.draw_visitor(1280, 720, seed=1)
        out["visitor, 1280×720"] = (synth.green_screen(v.rgb, v.alpha, seed=1), v.alpha)
        # held out: a visitor the settings were not tuned on, and harsher compression
        v = synth.draw_visitor(w, h, seed=21)
        out["held-out visitor, JPEG quality 70"] = (
            synth.green_screen(v.rgb, v.alpha, seed=21, jpeg=70),
            v.alpha,
        )
        out["held-out visitor, JPEG quality 60"] = (
            synth.green_screen(v.rgb, v.alpha, seed=21, jpeg=60),
            v.alpha,
        )
    lem = _lemur()
    if lem is not None and not quick:
        fg, a = lem
        out["lemur"] = (synth.green_screen(fg, a, seed=4), a)
        out["lemur, dim uneven light"] = (
            synth.green_screen(fg, a, lighting=0.55, noise=4, seed=5),
            a,
        )
        f2, a2 = synth.add_greenish_object(fg, a)
        out["lemur, holding green-ish things"] = (synth.green_screen(f2, a2, seed=6), a2)
        # fur through heavy compression: the band must not be widened by the JPEG detector
        out["held-out lemur, JPEG quality 70"] = (synth.green_screen(fg, a, seed=9, jpeg=70), a)
    return out


def quality_rows(quick: bool = False) -> list[dict[str, Any]]:
    rows = []
    all_cases = cases(quick)
    sims = (0.04, 0.08, 0.12, 0.18, 0.27) if quick else None
    blends = (0.0, 0.05, 0.12) if quick else None
    fixed = (0.1, 0.05)  # FFmpeg tuned on the plain visitor (see the sweep), kept fixed
    for name, (frame, truth) in all_cases.items():
        ours = scores(key_frame(frame).alpha, truth)
        kw = {} if sims is None else {"similarities": sims, "blends": blends}
        anchor = ffmpeg_best(frame, truth, synth.PLATE_RGB, **kw)
        for metric, unit in (("sad", "SAD/1000"), ("mse", "MSE"), ("gradient", "grad/1000")):
            rows.append(
                {
                    "figure": f"{metric} — {name}",
                    "unit": unit,
                    "ours": ours[metric],
                    "anchor": f"FFmpeg chromakey+despill, best sweep {anchor.settings[metric]}",
                    "anchor_value": anchor.best[metric],
                    "ratio": anchor.best[metric] / max(ours[metric], 1e-12),
                }
            )
        if "green-ish" in name:
            fx = scores(ffmpeg_chromakey(frame, synth.PLATE_RGB, [fixed])[0], truth)
            rows.append(
                {
                    "figure": f"sad — {name} (fixed-threshold key)",
                    "unit": "SAD/1000",
                    "ours": ours["sad"],
                    "anchor": f"FFmpeg at a fixed {fixed}",
                    "anchor_value": fx["sad"],
                    "ratio": fx["sad"] / max(ours["sad"], 1e-12),
                }
            )
    return rows


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _ffmpeg_fps(frame: np.ndarray, bg: np.ndarray, n: int) -> float:
    h, w = frame.shape[:2]
    with tempfile.TemporaryDirectory() as tmp:
        fr, bgp = Path(tmp, "f.raw"), Path(tmp, "b.raw")
        fr.write_bytes(np.ascontiguousarray(frame).tobytes())
        bgp.write_bytes(np.ascontiguousarray(bg).tobytes())
        raw = ["-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", "25"]
        cmd = [
            ffmpeg_exe(), "-v", "error", "-stream_loop", str(n - 1), *raw, "-i", str(fr),
            "-stream_loop", str(n - 1), *raw, "-i", str(bgp), "-filter_complex",
            "[0:v]chromakey=0x30B248:0.1:0.05,format=rgba,despill=type=green[k];"
            "[1:v][k]overlay=format=auto,format=rgb24", "-frames:v", str(n), "-f", "null", "-",
        ]  # fmt: skip
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, timeout=600)
        return n / (time.perf_counter() - t)


def speed_rows(quick: bool = False) -> list[dict[str, Any]]:
    """Frames/s of ours and FFmpeg's chain, measured in alternating rounds (this machine is
    shared: load comes and goes), the best round of each kept.

    Our CPU time a frame is measured with Numba on one thread (idle worker threads of a
    parallel pool spin, which a shared machine bills as CPU time without it being work);
    the frame rate with all cores. FFmpeg's CPU time is that of its whole process tree."""
    import numba

    rows = []
    sizes = [(640, 360)] if quick else [(1280, 720), (1920, 1080)]
    n, rounds = (5, 1) if quick else (20, 3)
    threads = numba.get_num_threads()
    for w, h in sizes:
        v = synth.draw_visitor(w, h, seed=5)
        frame = synth.green_screen(v.rgb, v.alpha, seed=5)
        bg = np.empty_like(frame)
        bg[:] = (90, 70, 50)
        keyer = Keyer(KeySettings(temporal=0.4))
        keyer.key(frame, bg)  # compile / warm up
        ours, anchor = 0.0, 0.0
        cpu_ours, cpu_ff = math.inf, math.inf
        for _ in range(rounds):
            t = time.perf_counter()
            for _ in range(n):
                keyer.key(frame, bg)
            ours = max(ours, n / (time.perf_counter() - t))
            numba.set_num_threads(1)
            try:
                c = time.process_time()
                for _ in range(n):
                    keyer.key(frame, bg)
                cpu_ours = min(cpu_ours, (time.process_time() - c) / n)
            finally:
                numba.set_num_threads(threads)
            c = _children_cpu()
            anchor = max(anchor, _ffmpeg_fps(frame, bg, n))
            cpu_ff = min(cpu_ff, (_children_cpu() - c) / n)
        rows.append(
            {
                "figure": f"CPU time a frame, {w}×{h}",
                "unit": "ms (less load-bound)",
                "ours": 1000 * cpu_ours,
                "anchor": "FFmpeg chromakey,despill + overlay (same run)",
                "anchor_value": 1000 * cpu_ff,
                "ratio": cpu_ff / max(cpu_ours, 1e-12),
            }
        )
        cores = os.cpu_count() or 1
        rows.append(
            {
                "figure": f"frames/s {cores} idle cores' CPU time allows, {w}×{h}",
                "unit": f"{cores} × 1000 / CPU ms",
                "ours": cores * 1.0 / max(cpu_ours, 1e-12),
                "anchor": "FFmpeg, the same from its CPU time",
                "anchor_value": cores * 1.0 / max(cpu_ff, 1e-12),
                "ratio": cpu_ff / max(cpu_ours, 1e-12),
            }
        )
        rows.append(
            {
                "figure": f"key + despill + composite, {w}×{h}",
                "unit": f"frames/s on {os.cpu_count()} cores",
                "ours": ours,
                "anchor": "FFmpeg chromakey,despill + overlay (same run, alternating rounds)",
                "anchor_value": anchor,
                "ratio": ours / anchor,
            }
        )
    return rows


def scale_rows(quick: bool = False) -> list[dict[str, Any]]:
    worst = 0.0
    # heights whose figure fits in both pictures (Henry's floor is 548 px from the top)
    heights = (152, 174, 201) if quick else (120, 140, 152, 165, 174, 188, 201, 210)
    for art_id in ("henry-viii", "great-wave"):
        art = load_artwork(art_id)
        for cm in heights:
            v = synth.draw_visitor(480, 300, figure_height=150 + cm % 90, seed=cm)
            res = key_frame(synth.green_screen(v.rgb, v.alpha, seed=cm))
            _, placed, _ = place_visitor(
                art.image(),
                res.foreground,
                res.alpha,
                visitor_cm=cm,
                reference_cm=art.reference.size_cm,
                reference_px=art.reference.pixels,
                anchor=art.anchor,
            )
            rows = np.flatnonzero((placed > 0.5).any(axis=1))
            got = rows[-1] - rows[0] + 1
            want = cm / art.reference.size_cm * art.reference.pixels
            worst = max(worst, abs(got - want))
    return [
        {
            "figure": "visitor height in the painting vs the formula (worst case)",
            "unit": "px",
            "ours": worst,
            "anchor": "the issue's tolerance",
            "anchor_value": 1.0,
            "ratio": 1.0 / max(worst, 1e-9),
        }
    ]


def run(quick: bool = False) -> list[dict[str, Any]]:
    return quality_rows(quick) + scale_rows(quick) + speed_rows(quick)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--json", action="store_true", help="rows as one JSON list")
    ap.add_argument("--quick", action="store_true", help="small sizes")
    ap.add_argument("--speed", action="store_true", help="only the speed rows")
    args = ap.parse_args(argv)
    rows = speed_rows(args.quick) if args.speed else run(args.quick)
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"1-minute load at the end: {load:.2f} on {os.cpu_count()} cores")
    print(f"{'figure':62s} {'unit':22s} {'ours':>10s} {'anchor':>10s} {'ratio':>7s}")
    for r in rows:
        print(
            f"{r['figure'][:62]:62s} {r['unit'][:22]:22s} {r['ours']:10.4g} "
            f"{r['anchor_value']:10.4g} {r['ratio']:7.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
