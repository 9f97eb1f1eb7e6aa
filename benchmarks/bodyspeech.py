"""Benchmark of cgvr.bodyspeech: `cgvr bodyspeech` end to end on 60 s of speech, by stage.

The issue's bound: the whole command (speech analysis + gesture synthesis + face + glb export)
on 60 s of speech in at most 5 s on 2 cores. The recordings are ../shared/data/speech's (whole
files one after another until 60 s, with their transcripts), run through ``cgvr.cli.main`` in
a new process as a user runs it — "first run on a machine" with an empty gesture cache (the
default gesture graph built and cached), "cold" with it (imports, graph read from the cache) —
and in this process: the first run, then "warm", a second run on the same recording with the
analysis cache emptied. Each stage split (speech / gesture / face / export) is given for the
cold new-process run and the warm one; wall time grows with the machine's load (the report
prints the 1-minute load average), CPU time less so.

Stage rows: ``speech`` against issue 3's bound for ``analyze`` (2 s / 60 s), ``gesture``
against issue 6's synthesis bound (0.5 s), ``face`` against issue 5's whole-lipsync bound (3 s),
``export`` (glb + audio copy) against what the 5 s leave after the speech and gesture bounds
(2.5 s). ratio > 1: we are better (anchor / ours). Run:
``uv run python benchmarks/bodyspeech.py [--json] [--seconds 60]``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from cgvr.core.audio import load_audio, save_audio

DATA = Path(
    os.environ.get("CGVR_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")
)
NAMES = ("LJ050-0276", "LJ050-0277", "LJ050-0278", "acoustic_corpus", "61-70968-0000")
SAMPLE = (
    "Speaking avatars need gestures. This system finds the pitch accents in any speech, "
    "and the strongest ones drive the biggest movements."
)


def _transcript(name: str) -> str:
    lab = DATA / "speech" / f"{name}.lab"
    if lab.exists():
        return lab.read_text()
    from cgvr.speech.textgrid import read_textgrid

    tg = read_textgrid(DATA / "speech" / f"{name}.TextGrid")
    return " ".join(w for _s, _e, w in tg.labelled("words"))


def speech_material(seconds: float) -> tuple[np.ndarray, int, str]:
    """``seconds`` of real speech with its text: the shared recordings, or (without them)
    the espeak-ng sample sentence repeated."""
    parts, texts, total = [], [], 0.0
    if (DATA / "speech").is_dir():
        while total < seconds:
            for name in NAMES:
                x, _ = load_audio(DATA / "speech" / f"{name}.wav", sample_rate=16000, mono=True)
                parts.append(x[:, 0])
                texts.append(_transcript(name))
                total += len(x) / 16000
                if total >= seconds:
                    break
        return np.concatenate(parts), 16000, " ".join(texts)
    from cgvr.core.audio import resample
    from cgvr.speech import synthesize

    syn = synthesize(SAMPLE)
    one = resample(np.asarray(syn.audio, np.float32), syn.sample_rate, 16000)
    reps = max(1, int(np.ceil(seconds / (len(one) / 16000))))
    return np.tile(one, reps), 16000, " ".join([SAMPLE] * reps)


def run_command(wav: Path, text: Path, out: Path) -> tuple[float, dict]:
    """Wall time of ``cgvr bodyspeech`` in this process and its --json document."""
    from cgvr.bodyspeech import pipeline
    from cgvr.cli import main

    pipeline._speech_cache.clear()  # every run analyzes the recording again
    buf = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        code = main(["bodyspeech", str(wav), "-t", str(text), "-o", str(out), "--json"])
    elapsed = time.perf_counter() - t0
    if code != 0:
        raise SystemExit(f"cgvr bodyspeech failed with exit code {code}")
    return elapsed, json.loads(buf.getvalue())


def run_fresh_process(
    wav: Path, text: Path, out: Path, cache: Path | None = None
) -> tuple[float, float, dict]:
    """Wall and CPU seconds of ``cgvr bodyspeech`` in a new Python process (imports, the
    default gesture graph from the user cache or, with ``cache`` an empty folder, built), and
    its --json document."""
    import resource
    import subprocess
    import sys

    env = dict(os.environ)
    if cache is not None:
        env["CGVR_CACHE_DIR"] = str(cache)
    code = "import sys; from cgvr.cli import main; sys.exit(main(sys.argv[1:]))"
    args = [sys.executable, "-c", code, "bodyspeech", str(wav), "-t", str(text), "-o", str(out)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run([*args, "--json"], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"cgvr bodyspeech failed ({done.returncode}): {done.stderr[-400:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, json.loads(done.stdout)


def _row(figure: str, ours: float, anchor: str, value: float) -> dict:
    ours = max(round(ours, 3), 0.001)
    return {"figure": figure, "unit": "s", "ours": ours, "anchor": anchor,
            "anchor_value": round(value, 3), "ratio": round(value / ours, 3)}  # fmt: skip


def rows(seconds: float = 60.0, first_run: bool = True) -> list[dict]:
    x, rate, text = speech_material(seconds)
    dur = len(x) / rate
    scale = dur / 60.0
    out: list[dict] = []
    with tempfile.TemporaryDirectory() as d:
        wav, txt = Path(d) / "talk.wav", Path(d) / "talk.txt"
        save_audio(wav, x, rate)
        txt.write_text(text)
        first = Path(d) / "empty-cache"
        first.mkdir()
        fresh: dict[str, tuple[float, float, dict]] = {}
        # a new process, as a user runs the command: first ever (the default gesture graph is
        # built and cached), then cold (imports; the graph read from the user cache)
        if first_run:
            fresh["first run on a machine"] = run_fresh_process(wav, txt, Path(d) / "f.glb", first)
        fresh["cold, new process"] = run_fresh_process(wav, txt, Path(d) / "c.glb")
        runs = {}
        for label in ("in-process first", "warm"):
            runs[label] = run_command(wav, txt, Path(d) / f"{label[:4]}.glb")
        for label, (wall, cpu, doc) in fresh.items():
            out.append(_row(
                f"cgvr bodyspeech end to end ({label}), {dur:.0f} s of speech, "
                f"{doc['accents']} accents, {doc['gestures']} gestures, wall",
                wall, "issue bound (2 cores)", 5.0 * scale,
            ))  # fmt: skip
            out.append(_row("  the same, CPU time", cpu, "issue bound (2 cores)", 5.0 * scale))
        for label, (wall, _doc) in runs.items():
            out.append(_row(
                f"cgvr bodyspeech end to end ({label}), {dur:.0f} s of speech, wall",
                wall, "issue bound (2 cores)", 5.0 * scale,
            ))  # fmt: skip
        bounds = {
            "speech": ("issue 3 bound for analyze", 2.0),
            "gesture": ("issue 6 bound for synthesis", 0.5),
            "face": ("issue 5 bound for the whole lipsync", 3.0),
            "export": ("5 s less the speech and gesture bounds", 2.5),
        }
        splits = {"cold, new process": fresh["cold, new process"][2], "warm": runs["warm"][1]}
        for label, doc in splits.items():
            t = doc["timings"]
            for stage, (anchor, bound) in bounds.items():
                ours = t.get(stage, 0.0) + (t.get("combine", 0.0) if stage == "face" else 0.0)
                out.append(_row(f"stage {stage} ({label})", ours, anchor, bound * scale))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--json", action="store_true", help="print the rows as one JSON list")
    ap.add_argument("--seconds", type=float, default=60.0, help="length of the speech")
    args = ap.parse_args()
    data = rows(args.seconds)
    load = os.getloadavg()[0]
    if args.json:
        print(json.dumps(data, indent=2))
        return
    w = max(len(r["figure"]) for r in data)
    print(f"{'figure':<{w}}  {'ours':>8}  {'anchor':>8}  {'ratio':>6}  anchor is")
    for r in data:
        print(f"{r['figure']:<{w}}  {r['ours']:>7.3f}{r['unit']}  {r['anchor_value']:>7.3f}"
              f"{r['unit']}  {r['ratio']:>6.2f}  {r['anchor']}")  # fmt: skip
    print(f"(1-minute load average {load:.2f} on {os.cpu_count()} CPUs)")


if __name__ == "__main__":
    main()
