"""Benchmark of cgvr.batch: throughput of `lipsync` over many short dialogue lines.

N short lines (espeak-ng sentences, 1–3 s, with their transcripts in a manifest) go through
``run_batch("lipsync", …)`` four ways in one run: the local process pool with 1 and 2 workers and
Ray (a local instance) with 1 and 2 workers. Each run starts from an empty OUTDIR and counts
from the call to the report (worker start-up included). Anchors:

* throughput, for the whole run and in steady state: the same items through the job function in
  a plain loop in this process (what one file at a time costs, warmed); ratio = ours / loop;
* Ray's overhead at 1 and 2 workers against the local pool with as many, for the whole run and per
  item in steady state (the journal's finish times of the middle 80 % of items); anchor: the issue's
  10 % bound; ratio = 10 % / ours;
* the cost model: steady seconds per item per core (from the 2-worker local run) → hours for 100 000
  lines on K machines of 2 cores (printed; the anchor is the loop on one core).

Every figure carries the 1-minute load average taken right after it: the machine is shared, so
compare figures taken at a similar load. Workers are warmed (the job's ``warmup``, in the pool's
initializer / one Ray task a slot) and Ray starts with the minimum (no dashboard, no log
streaming, a 96 MiB object store, no runtime env).

ratio > 1: we are better. Run: ``uv run --extra cluster python benchmarks/batch.py [--items N]
[--backends local,ray] [--workers 1,2] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cgvr.batch import get_job, run_batch
from cgvr.core.audio import save_audio

TEXT = (
    "the ship sails at dawn if the wind holds we will reach the harbour before the storm "
    "nobody told me the bridge was closed bring the lantern and follow me quietly "
    "I have seen this map before it leads to the old mill by the river"
)
WORDS = TEXT.split()


def make_lines(folder: Path, n: int, seed: int = 0) -> Path:
    """``n`` spoken lines and their manifest (input, transcript)."""
    from cgvr.speech import synthesize

    rng = np.random.default_rng(seed)
    rows = ["input,transcript"]
    for i in range(n):
        k = int(rng.integers(3, 9))
        start = int(rng.integers(0, len(WORDS) - k))
        text = " ".join(WORDS[start : start + k])
        syn = synthesize(text)
        save_audio(folder / f"line{i:04d}.wav", np.asarray(syn.audio), syn.sample_rate)
        rows.append(f"line{i:04d}.wav,{text}")
    manifest = folder / "lines.csv"
    manifest.write_text("\n".join(rows) + "\n")
    return manifest


def loop_seconds(manifest: Path, out: Path) -> float:
    """The anchor: every item through the job function, one after another, in this process."""
    import csv

    job = get_job("lipsync")
    out.mkdir(parents=True, exist_ok=True)
    rows = list(csv.DictReader(manifest.open()))
    params = job.resolve({"format": "tsv"})
    job.run(manifest.parent / rows[0]["input"], {**params, "transcript": rows[0]["transcript"]},
            out / "warm", None)  # fmt: skip
    t0 = time.perf_counter()
    for r in rows:
        p = {**params, "transcript": r["transcript"]}
        job.run(manifest.parent / r["input"], p, out / Path(r["input"]).stem, None)
    return time.perf_counter() - t0


def batch_seconds(manifest: Path, out: Path, workers: int, ray: bool) -> tuple[float, float]:
    """(seconds from the call to the report, steady seconds an item): the second from the
    journal's finish times of the middle 80 % of the items, so start-up (spawning workers,
    starting Ray, first imports) is left out."""
    from cgvr.batch import Journal

    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    rep = run_batch("lipsync", [str(manifest)], out, {"format": "tsv"}, workers=workers, ray=ray)
    seconds = time.perf_counter() - t0
    if rep.failed or rep.done != rep.items:
        raise SystemExit(f"the batch failed: {rep.failures[:3]}")
    journal = Journal.read(out)
    assert journal is not None
    finished = sorted(r.finished for r in journal.records() if r.finished is not None)
    journal.close()
    lo, hi = int(0.1 * len(finished)), int(0.9 * len(finished))
    steady = (finished[hi] - finished[lo]) / max(hi - lo, 1)
    return seconds, steady


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def rows(
    n: int, backends: tuple[str, ...] = ("local", "ray"), counts: tuple[int, ...] = (1, 2)
) -> list[dict]:
    """Every figure, each with the 1-minute load average measured right after its run (the
    machine is shared: compare figures taken at a similar load)."""
    tmp = Path(tempfile.mkdtemp(prefix="cgvr-bench-batch-"))
    try:
        print(f"making {n} lines…", file=sys.stderr)
        manifest = make_lines(tmp, n)
        loop = loop_seconds(manifest, tmp / "loop")
        loop_load = _load()
        print(f"loop: {loop:.1f} s (load {loop_load})", file=sys.stderr)
        runs: dict[tuple[str, int], tuple[float, float, float]] = {}
        for backend in backends:
            for workers in counts:
                try:
                    s, per = batch_seconds(manifest, tmp / "out", workers, backend == "ray")
                except ImportError:
                    continue
                runs[backend, workers] = (s, per, _load())
                print(f"{backend} ×{workers}: {s:.1f} s, steady {per:.3f} s an item "
                      f"(load {runs[backend, workers][2]})", file=sys.stderr)  # fmt: skip
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    loop_rate = n / loop
    out = []
    for (backend, workers), (s, per, load) in runs.items():
        rate = n / s
        out.append({
            "figure": f"lipsync {n} lines, {backend} ×{workers}, whole run [load {load}]",
            "unit": "items/s",
            "ours": round(rate, 3),
            "anchor": f"one process, one file at a time [load {loop_load}]",
            "anchor_value": round(loop_rate, 3),
            "ratio": round(rate / loop_rate, 3),
        })  # fmt: skip
        out.append({
            "figure": f"lipsync {n} lines, {backend} ×{workers}, steady state [load {load}]",
            "unit": "items/s",
            "ours": round(1.0 / per, 3),
            "anchor": f"one process, one file at a time [load {loop_load}]",
            "anchor_value": round(loop_rate, 3),
            "ratio": round(1.0 / per / loop_rate, 3),
        })  # fmt: skip
    for workers in counts:
        if ("ray", workers) not in runs or ("local", workers) not in runs:
            continue
        (ray_s, ray_per, ray_load), (loc_s, loc_per, loc_load) = (
            runs["ray", workers],
            runs["local", workers],
        )
        load = f"[load {loc_load} / {ray_load}]"
        whole = 100.0 * (ray_s - loc_s) / loc_s
        out.append({
            "figure": f"Ray overhead ×{workers}, whole run incl. Ray start-up {load}",
            "unit": "%",
            "ours": round(whole, 2),
            "anchor": "issue bound",
            "anchor_value": 10.0,
            "ratio": round(10.0 / max(whole, 1e-3), 3) if whole > 0 else float("inf"),
        })  # fmt: skip
        pct = 100.0 * (ray_per - loc_per) / loc_per
        out.append({
            "figure": f"Ray overhead ×{workers} per item, steady state {load}",
            "unit": "%",
            "ours": round(pct, 2),
            "anchor": "issue bound",
            "anchor_value": 10.0,
            "ratio": round(10.0 / max(pct, 1e-3), 3) if pct > 0 else float("inf"),
        })  # fmt: skip
    if ("local", 2) in runs:
        per_item_core = runs["local", 2][1] * 2
        for machines in (1, 10, 100):
            hours = 100_000 * per_item_core / (2 * machines) / 3600
            loop_hours = 100_000 / loop_rate / 3600
            out.append({
                "figure": f"cost model: 100 000 lines on {machines} machine(s) of 2 cores",
                "unit": "hours",
                "ours": round(hours, 2),
                "anchor": "one process on one machine",
                "anchor_value": round(loop_hours, 2),
                "ratio": round(loop_hours / hours, 2),
            })  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--items", type=int, default=200)
    ap.add_argument("--backends", default="local,ray", help="comma-separated: local, ray")
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    backends = tuple(b.strip() for b in args.backends.split(",") if b.strip())
    counts = tuple(int(w) for w in args.workers.split(",") if w.strip())
    table = rows(args.items, backends, counts)
    if args.json:
        print(json.dumps(table))
        return
    print(f"{'figure':<72} {'ours':>10} {'anchor':>10} {'ratio':>7}  unit")
    for r in table:
        print(f"{r['figure']:<72} {r['ours']:>10} {r['anchor_value']:>10} {r['ratio']:>7}  "
              f"{r['unit']}")  # fmt: skip


if __name__ == "__main__":
    main()
