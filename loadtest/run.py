"""Load the studio: N concurrent clients running real jobs and page loads for a while.

``uv run python loadtest/run.py --clients 50 --minutes 2``

Starts the studio as its own process on loopback (or uses ``--url``, which must be loopback),
makes the test material (a spoken sentence from espeak-ng, a generated BVH take), then:

1. runs every kind of request **alone**, one after another, and keeps its result (the job's
   JSON without ids and times, and the SHA-256 of every output file): the reference;
2. lets ``--clients`` clients loose at once for ``--minutes``: each, in a loop, loads pages
   (the index, system pages, the kit, the page list) or runs a job — speech analysis (Praat +
   pocketsphinx), lip-sync (speech → face animation → glb), BVH → glb and audio → 16 kHz WAV
   conversions — uploading its input, following the job's event stream as the page does, and
   downloading every output;
3. compares every result with the reference and prints the figures.

Each client talks from its own loopback address (127.0.0.2, 127.0.0.3, …), so the studio's
per-client limit sees 50 clients, as it would on a LAN. The studio's "busy" answers are part of
its design: a 429 (this client has too many unfinished jobs) or 503 (the queue is full) is
retried after ``Retry-After`` (or a short back-off) and counted apart from errors. An error is
anything else: a 5xx, an unexpected 4xx, a failed job, a broken connection, a time-out, or a
result that differs from the reference.

Exit 0 when there were no errors and no mismatches; 1 otherwise. ``--json`` prints the summary
as one JSON document.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import hashlib
import ipaddress
import json
import random
import sys
import tempfile
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cgvr_loadtest import kill_studio, make_bvh, studio_process

MAX_CLIENTS = 200
MAX_MINUTES = 30.0
PAGES = ["/", "/speech/", "/face/", "/files/", "/static/kit/kit.js", "/api/pages", "/api/health"]
#: Keys whose values differ between two identical requests (ids, clocks), not results.
VOLATILE = {
    "id",
    "key",
    "upload",
    "url",
    "created",
    "started",
    "finished",
    "job",
    "message",
    "analysis",
}
TRANSCRIPT = "The quick brown fox jumps over the lazy dog."


# -- material -----------------------------------------------------------------------------


@dataclass
class Material:
    wav: bytes
    bvh: bytes


def make_material() -> Material:
    """A spoken sentence (espeak-ng, 16-bit WAV) and a 600-frame BVH take, generated here."""
    from cgvr.core.audio import save_audio
    from cgvr.speech import synthesize

    syn = synthesize(TRANSCRIPT)
    with tempfile.TemporaryDirectory() as tmp:
        wav_path = Path(tmp) / "speech.wav"
        save_audio(wav_path, syn.audio, syn.sample_rate)
        wav = wav_path.read_bytes()
    return Material(wav=wav, bvh=make_bvh())


# -- figures ------------------------------------------------------------------------------


@dataclass
class Figures:
    page_latency: list[float] = field(default_factory=list)
    job_latency: dict[str, list[float]] = field(default_factory=dict)
    jobs_done: dict[str, int] = field(default_factory=dict)
    pages: int = 0
    requests: int = 0
    busy_429: int = 0
    busy_503: int = 0
    errors: list[str] = field(default_factory=list)
    mismatches: list[str] = field(default_factory=list)

    def error(self, text: str) -> None:
        if len(self.errors) < 200:
            self.errors.append(text)
        else:
            self.errors.append("…")


def percentile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    v = sorted(values)
    k = min(len(v) - 1, max(0, round(q / 100 * (len(v) - 1))))
    return v[k]


def normalized(value: Any) -> Any:
    """A job result without what differs between two identical requests (ids, clocks)."""
    if isinstance(value, dict):
        return {k: normalized(v) for k, v in sorted(value.items()) if k not in VOLATILE}
    if isinstance(value, list):
        return [normalized(v) for v in value]
    return value


class Unexpected(Exception):
    """A response that is neither a success nor the studio's designed 'busy'."""


# -- one client ---------------------------------------------------------------------------


class Client:
    def __init__(self, http: httpx.AsyncClient, figures: Figures, material: Material) -> None:
        self.http = http
        self.fig = figures
        self.mat = material

    async def request(self, method: str, url: str, **kw: Any) -> httpx.Response:
        """One request; 429/503 are waited out (Retry-After) and counted, never errors."""
        for _attempt in range(1000):
            self.fig.requests += 1
            r = await self.http.request(method, url, **kw)
            if r.status_code in (429, 503):
                if r.status_code == 429:
                    self.fig.busy_429 += 1
                else:
                    self.fig.busy_503 += 1
                wait = r.headers.get("retry-after")
                delay = float(wait) if wait and wait.replace(".", "", 1).isdigit() else 0.5
                await asyncio.sleep(delay * random.uniform(0.8, 1.6))
                continue
            if r.status_code >= 400:
                raise Unexpected(f"{method} {url} → {r.status_code}: {r.text[:200]}")
            return r
        raise Unexpected(f"{method} {url}: still busy after 1000 tries")

    async def page(self, path: str) -> None:
        t0 = time.perf_counter()
        r = await self.request("GET", path)
        await r.aread()
        self.fig.page_latency.append(time.perf_counter() - t0)
        self.fig.pages += 1

    async def follow(self, job_id: str) -> dict[str, Any]:
        """Follow the job's event stream to its end (as the page's kit does)."""
        final: dict[str, Any] | None = None
        for _reconnect in range(100):
            async with self.http.stream("GET", f"/api/jobs/{job_id}/events") as r:
                if r.status_code != 200:
                    raise Unexpected(f"events of {job_id} → {r.status_code}")
                kind = ""
                async for line in r.aiter_lines():
                    if line.startswith("event: "):
                        kind = line[7:]
                    elif line.startswith("data: ") and kind in {"end", "gone"}:
                        final = json.loads(line[6:])
                        break
            if final is not None:
                break  # else the stream's lifetime ended: reconnect, as EventSource does
        if final is None or final.get("status") != "done":
            raise Unexpected(f"job {job_id} ended {final and final.get('status')}: {final}")
        return final

    async def outputs(self, job: dict[str, Any]) -> dict[str, str]:
        hashes = {}
        for out in job["outputs"]:
            r = await self.request("GET", out["url"])
            hashes[out["name"]] = hashlib.sha256(r.content).hexdigest()
        return hashes

    async def upload(self, route: str, name: str, data: bytes, kind: str) -> str:
        r = await self.request("POST", route, files={"file": (name, data, kind)})
        return r.json()["upload"]

    async def run_job(self, name: str) -> tuple[Any, dict[str, str]]:
        mat = self.mat
        if name == "speech-analysis":
            up = await self.upload("/api/speech/upload", "speech.wav", mat.wav, "audio/wav")
            body = {"upload": up, "transcript": TRANSCRIPT}
            r = await self.request("POST", "/api/speech/analyze", json=body)
        elif name == "lipsync":
            up = await self.upload("/api/face/upload", "speech.wav", mat.wav, "audio/wav")
            body = {"upload": up, "transcript": TRANSCRIPT, "fallback": True}
            r = await self.request("POST", "/api/face/animate", json=body)
        elif name == "bvh-to-glb":
            up = await self.upload("/api/files/motion", "take.bvh", mat.bvh, "text/plain")
            r = await self.request("POST", f"/api/files/motion/{up}/convert", json={"to": "glb"})
        elif name == "audio-to-16k":
            up = await self.upload("/api/files/audio", "speech.wav", mat.wav, "audio/wav")
            r = await self.request("POST", f"/api/files/audio/{up}/convert")
        else:
            raise ValueError(name)
        job = await self.follow(r.json()["job"])
        return normalized(job["result"]), await self.outputs(job)


JOBS = ["speech-analysis", "lipsync", "bvh-to-glb", "audio-to-16k"]


async def client_loop(
    client: Client,
    deadline: float,
    reference: dict[str, tuple[Any, dict[str, str]]],
    rng: random.Random,
    kinds: list[str],
) -> None:
    fig = client.fig
    while time.monotonic() < deadline:
        try:
            if rng.random() < 0.6:
                await client.page(rng.choice(PAGES))
                await asyncio.sleep(rng.uniform(0.05, 0.3))  # a person reading
                continue
            name = rng.choice(kinds)
            t0 = time.perf_counter()
            got = await client.run_job(name)
            fig.job_latency.setdefault(name, []).append(time.perf_counter() - t0)
            fig.jobs_done[name] = fig.jobs_done.get(name, 0) + 1
            if got != reference[name]:
                fig.mismatches.append(f"{name}: {_diff(reference[name], got)}")
        except (Unexpected, httpx.HTTPError, json.JSONDecodeError, KeyError) as exc:
            where = ""
            if isinstance(exc, httpx.HTTPError):
                with contextlib.suppress(RuntimeError):
                    where = f" ({exc.request.method} {exc.request.url.path})"
            fig.error(f"{type(exc).__name__}{where}: {exc}"[:300])


def _diff(want: tuple[Any, dict[str, str]], got: tuple[Any, dict[str, str]]) -> str:
    if want[1] != got[1]:
        return f"output files differ: {sorted(set(want[1].items()) ^ set(got[1].items()))[:4]}"
    return "result JSON differs at " + _first_difference(want[0], got[0])


def _first_difference(a: Any, b: Any, path: str = "") -> str:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if a.get(k) != b.get(k):
                return _first_difference(a.get(k), b.get(k), f"{path}.{k}")
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            if x != y:
                return _first_difference(x, y, f"{path}[{i}]")
    return f"{path or '.'}: {json.dumps(a)[:120]} vs {json.dumps(b)[:120]}"


def _client(base: str, index: int, timeout: float) -> httpx.AsyncClient:
    # Each client from its own loopback address: the studio's per-client limit sees them apart.
    local = f"127.0.{(index + 2) // 250}.{(index + 2) % 250 + 1}"
    # Idle connections are dropped after 2 s, before the server's keep-alive (5 s) closes them:
    # otherwise a request sent just as the server closes gets a reset (browsers retry those).
    limits = httpx.Limits(keepalive_expiry=2.0)
    transport = httpx.AsyncHTTPTransport(local_address=local, retries=0, limits=limits)
    return httpx.AsyncClient(base_url=base, transport=transport, timeout=timeout)


async def run_load(
    base: str,
    *,
    clients: int,
    seconds: float,
    material: Material,
    seed: int = 0,
    timeout: float = 300.0,
    jobs: list[str] | None = None,
    log: Callable[[str], None] = lambda s: print(s, file=sys.stderr),
) -> dict[str, Any]:
    """The whole run against the studio at ``base``; returns the summary.

    ``jobs`` picks among :data:`JOBS` (default: all).
    """
    kinds = list(jobs or JOBS)
    fig = Figures()
    reference: dict[str, tuple[Any, dict[str, str]]] = {}
    async with _client(base, 0, timeout) as http:
        alone = Client(http, Figures(), material)
        for name in kinds:
            log(f"loadtest: {name} alone (the reference)")
            reference[name] = await alone.run_job(name)
            again = await alone.run_job(name)
            if again != reference[name]:
                raise SystemExit(f"loadtest: {name} differs between two runs alone: "
                                 f"{_diff(reference[name], again)}")  # fmt: skip
    log(f"loadtest: {clients} clients for {seconds:.0f} s")
    http_clients = [_client(base, i + 1, timeout) for i in range(clients)]
    deadline = time.monotonic() + seconds
    t0 = time.perf_counter()
    try:
        tasks: list[Awaitable[None]] = [
            client_loop(
                Client(h, fig, material), deadline, reference, random.Random(seed + i), kinds
            )
            for i, h in enumerate(http_clients)
        ]
        await asyncio.gather(*tasks)
    finally:
        for h in http_clients:
            await h.aclose()
    wall = time.perf_counter() - t0
    return summary(fig, clients=clients, seconds=wall)


def summary(fig: Figures, *, clients: int, seconds: float) -> dict[str, Any]:
    ms = lambda v: None if v is None else round(v * 1000, 1)  # noqa: E731
    return {
        "clients": clients,
        "seconds": round(seconds, 1),
        "requests": fig.requests,
        "pages": fig.pages,
        "page_p50_ms": ms(percentile(fig.page_latency, 50)),
        "page_p95_ms": ms(percentile(fig.page_latency, 95)),
        "page_max_ms": ms(max(fig.page_latency, default=None) if fig.page_latency else None),
        "jobs": dict(sorted(fig.jobs_done.items())),
        "job_p50_s": {
            k: round(percentile(v, 50) or 0, 2) for k, v in sorted(fig.job_latency.items())
        },
        "job_p95_s": {
            k: round(percentile(v, 95) or 0, 2) for k, v in sorted(fig.job_latency.items())
        },
        "busy_429": fig.busy_429,
        "busy_503": fig.busy_503,
        "errors": len(fig.errors),
        "mismatches": len(fig.mismatches),
        "error_samples": fig.errors[:10],
        "mismatch_samples": fig.mismatches[:10],
    }


def _loopback_url(url: str) -> str:
    host = urlsplit(url).hostname or ""
    try:
        ok = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        ok = False
    if not ok:
        raise SystemExit(f"loadtest: {url} is not on loopback; this script only loads this machine")
    return url.rstrip("/")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--clients", type=int, default=50, help="concurrent clients (default 50)")
    ap.add_argument("--minutes", type=float, default=2.0, help="how long (default 2)")
    ap.add_argument("--seconds", type=float, help="how long, in seconds (overrides --minutes)")
    ap.add_argument("--url", help="a studio already running on loopback (default: start one)")
    ap.add_argument("--workers", type=int, default=2, help="the started studio's job workers")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", nargs="+", choices=JOBS, help="the jobs to run (default: all)")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = ap.parse_args(argv)
    if not 1 <= args.clients <= MAX_CLIENTS:
        ap.error(f"--clients must be between 1 and {MAX_CLIENTS}")
    seconds = args.seconds if args.seconds is not None else args.minutes * 60
    if not 0 < seconds <= MAX_MINUTES * 60:
        ap.error(f"the run must last between 0 and {MAX_MINUTES:.0f} minutes")
    material = make_material()
    proc = None
    if args.url:
        base = _loopback_url(args.url)
    else:
        proc, base = studio_process(workers=args.workers)
    try:
        result = asyncio.run(
            run_load(base, clients=args.clients, seconds=seconds, material=material,
                     seed=args.seed, jobs=args.jobs)
        )  # fmt: skip
        if proc is not None and proc.poll() is not None:
            result["errors"] += 1
            result["error_samples"].append(f"the studio died (exit {proc.returncode})")
    finally:
        if proc is not None:
            with contextlib.suppress(Exception):
                kill_studio(proc)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print_table(result)
    return 0 if result["errors"] == 0 and result["mismatches"] == 0 else 1


def print_table(r: dict[str, Any]) -> None:
    rows = [
        ("clients", r["clients"]),
        ("seconds", r["seconds"]),
        ("requests", r["requests"]),
        ("page loads", r["pages"]),
        (
            "page latency p50 / p95 / max (ms)",
            f"{r['page_p50_ms']} / {r['page_p95_ms']} / {r['page_max_ms']}",
        ),
        *(
            (f"jobs {k} (p50 / p95 s)", f"{n} ({r['job_p50_s'][k]} / {r['job_p95_s'][k]})")
            for k, n in r["jobs"].items()
        ),
        ("busy answers 429 / 503 (retried)", f"{r['busy_429']} / {r['busy_503']}"),
        ("errors", r["errors"]),
        ("results different from alone", r["mismatches"]),
    ]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    for s in r["error_samples"] + r["mismatch_samples"]:
        print("  ", s)


if __name__ == "__main__":
    raise SystemExit(main())
