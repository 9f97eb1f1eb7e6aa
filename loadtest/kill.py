"""Kill -9 writers at random moments and check that no file is ever half-written.

``uv run python loadtest/kill.py --kills 50``

Two kinds of writer, each killed ``--kills`` times with SIGKILL (no clean-up code runs, as in a
power cut) at a moment drawn uniformly over how long the run takes when left alone:

* **the CLI** — ``cgvr motion convert big.bvh -o out.glb`` (an output) and ``cgvr
  bodyspeech-profile new … -o p.bsprofile`` (a profile), alternately, each over an older
  complete version of its file;
* **the studio** — ``cgvr studio`` saving BodySpeech profiles (``POST
  /api/bodyspeech/profiles``) in a loop, killed mid-stream and started again.

After every kill: the file is byte-for-byte the old complete version or the new complete
version (the same command's result when not killed); the studio starts again cleanly, lists
every saved profile without an error, each equal to one of the versions sent, and the job
folder of the killed studio has been swept away. Left-over ``.part`` temporaries (a kill during
the write) are counted — they show the kill landed mid-write — and never listed as results.

Exit 0 when every check held; 1 otherwise. ``--json`` prints the figures as one JSON document.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cgvr_loadtest import kill_studio, make_bvh, studio_process

MAX_KILLS = 1000
CLI = [sys.executable, "-m", "cgvr"]


@dataclass
class Tally:
    kills: int = 0
    old: int = 0
    new: int = 0
    mid_write: int = 0  # a .part temporary was left: the kill came during the write
    restarts: int = 0
    corrupt: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kills": self.kills,
            "old_version": self.old,
            "new_version": self.new,
            "killed_mid_write": self.mid_write,
            "restarts": self.restarts,
            "corrupt": len(self.corrupt),
            "corrupt_samples": self.corrupt[:10],
        }


# -- the CLI ------------------------------------------------------------------------------


@dataclass
class Writer:
    name: str
    target: Path
    argv_old: list[str]
    argv_new: list[str]
    old_bytes: bytes = b""
    old: Any = None  # fingerprints (see fingerprint())
    new: Any = None
    seconds: float = 1.0


def fingerprint(data: bytes) -> Any:
    """What makes two versions of a file the same: its bytes, except that a profile (a zip)
    is its members' contents without its ``saved_at`` clock. None when it cannot be read whole
    (a torn file)."""
    if not data.startswith(b"PK"):
        return data
    import io
    import zipfile

    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            members = {}
            for name in sorted(z.namelist()):
                raw = z.read(name)  # checks the CRC
                if name.endswith(".json"):
                    doc = json.loads(raw)
                    if isinstance(doc, dict):
                        doc.pop("saved_at", None)
                    raw = json.dumps(doc, sort_keys=True).encode()
                members[name] = raw
            return members
    except (zipfile.BadZipFile, OSError, ValueError, EOFError):
        return None


def _run(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return time.perf_counter() - t0


def prepare_writers(
    work: Path, frames: int, kinds: tuple[str, ...] = ("output", "profile")
) -> list[Writer]:
    """The CLI writers (an output, a profile), with their old and new complete versions made
    by running them alone (twice, to check that a run alone is reproducible)."""
    (work / "small.bvh").write_bytes(make_bvh(frames // 4))
    (work / "big.bvh").write_bytes(make_bvh(frames))
    glb = work / "out" / "take.glb"
    prof = work / "out" / "calm.bsprofile"
    glb.parent.mkdir()
    writers = [
        Writer("cli output (motion convert → .glb)", glb,
               [*CLI, "motion", "convert", str(work / "small.bvh"), "-o", str(glb)],
               [*CLI, "motion", "convert", str(work / "big.bvh"), "-o", str(glb)]),
        Writer("cli profile (bodyspeech-profile new)", prof,
               [*CLI, "bodyspeech-profile", "new", "calm", "-o", str(prof), "--database",
                "aggressive"],
               [*CLI, "bodyspeech-profile", "new", "calm", "-o", str(prof), "--database",
                "neutral"]),
    ]  # fmt: skip
    writers = [w for w, kind in zip(writers, ("output", "profile"), strict=True) if kind in kinds]
    for w in writers:
        _run(w.argv_old)
        w.old_bytes = w.target.read_bytes()
        w.old = fingerprint(w.old_bytes)
        w.seconds = _run(w.argv_new)
        w.new = fingerprint(w.target.read_bytes())
        if w.old == w.new or w.old is None or w.new is None:
            raise SystemExit(f"kill: {w.name}: the old and new versions are not told apart")
        w.target.write_bytes(w.old_bytes)  # over the same old version (profiles count saves)
        _run(w.argv_new)
        if fingerprint(w.target.read_bytes()) != w.new:
            raise SystemExit(f"kill: {w.name}: two runs alone wrote different files")
    return writers


def kill_cli(writer: Writer, rng: random.Random, tally: Tally) -> None:
    """One kill of one CLI run over the old version of its file."""
    folder = writer.target.parent
    for stale in folder.glob(".*.part"):
        stale.unlink()
    from cgvr.core.io import write_bytes_atomic

    write_bytes_atomic(writer.target, writer.old_bytes)
    proc = subprocess.Popen(writer.argv_new, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # Half the kills anywhere in the run, half in its last third (where the writing is).
    start = 0.0 if rng.random() < 0.5 else writer.seconds * 0.67
    time.sleep(rng.uniform(start, writer.seconds * 1.05))
    proc.kill()
    proc.wait()
    tally.kills += 1
    if list(folder.glob(".*.part")):
        tally.mid_write += 1
    data = writer.target.read_bytes() if writer.target.exists() else b"<missing>"
    got = fingerprint(data)
    if got == writer.old:
        tally.old += 1
    elif got == writer.new:
        tally.new += 1
    else:
        state = "torn (unreadable)" if got is None else "complete but neither version"
        tally.corrupt.append(f"{writer.name}: {len(data)} bytes, {state}")
        keep = os.environ.get("CGVR_KILL_KEEP")
        if keep:  # keep the file for a look
            Path(keep).mkdir(parents=True, exist_ok=True)
            n = len(list(Path(keep).iterdir()))
            (Path(keep) / f"{n:03d}-{writer.target.name}").write_bytes(data)
            (Path(keep) / f"{n:03d}-old-{writer.target.name}").write_bytes(writer.old_bytes)
    strays = [p.name for p in folder.iterdir() if not p.name.endswith(".part")]
    if sorted(strays) != sorted({"take.glb", "calm.bsprofile"} & set(strays)):
        tally.corrupt.append(f"{writer.name}: unexpected files {strays}")


# -- the studio ---------------------------------------------------------------------------


def _visemes(base: dict[str, Any], version: int) -> dict[str, Any]:
    """The default viseme profile with one weight set from ``version`` (tells versions apart)."""
    doc = json.loads(json.dumps(base))
    for viseme in doc["visemes"].values():
        neutral = viseme.get("neutral")
        if isinstance(neutral, dict) and neutral:
            neutral[next(iter(neutral))] = round(0.5 + (version % 49) / 100, 2)
            break
    return doc


def kill_studio_once(
    profiles: Path, rng: random.Random, tally: Tally, sent: list[dict[str, Any]], run_s: float
) -> None:
    """Start the studio, check what the last one left, save profiles until it is killed."""
    proc, base = studio_process(workers=1, env={"CGVR_BODYSPEECH_PROFILES": str(profiles)})
    tally.restarts += 1
    http = httpx.Client(base_url=base, timeout=30)
    try:
        check_listing(http, tally, sent)
        root = _studio_root(proc.pid)
        setup = http.get("/api/bodyspeech/setup").json()
        stop = threading.Event()

        saved = [0]

        def save_loop() -> None:
            while not stop.is_set():
                version = len(sent)
                doc = _visemes(setup["visemes"], version)
                sent.append(doc)
                try:
                    r = http.post("/api/bodyspeech/profiles", json={"name": "take", "visemes": doc})
                except httpx.HTTPError:
                    return  # the kill
                if r.status_code != 200:
                    tally.corrupt.append(f"studio save answered {r.status_code}: {r.text[:120]}")
                    return
                saved[0] += 1

        parts_before = set(profiles.glob(".*.part"))
        saver = threading.Thread(target=save_loop, daemon=True)
        saver.start()
        deadline = time.monotonic() + 120
        while saved[0] < 1 and saver.is_alive() and time.monotonic() < deadline:
            time.sleep(0.01)  # a save is through: the kill lands among overwrites
        time.sleep(rng.uniform(0.0, run_s))
        kill_studio(proc)
        stop.set()
        saver.join(10)
        tally.kills += 1
        if set(profiles.glob(".*.part")) - parts_before:
            tally.mid_write += 1
        if root is not None:
            _pending_roots.append(root)  # the next start must sweep it
    finally:
        http.close()
        if proc.poll() is None:
            kill_studio(proc)


_pending_roots: list[Path] = []


def _studio_root(pid: int) -> Path | None:
    """The job folder of the studio process ``pid`` (its owner file names the pid)."""
    for folder in Path(tempfile.gettempdir()).glob("cgvr-studio-*"):
        try:
            if (folder / "owner").read_text().split()[1] == str(pid):
                return folder
        except (OSError, IndexError):
            continue
    return None


def check_listing(http: httpx.Client, tally: Tally, sent: list[dict[str, Any]]) -> None:
    """After a restart: every profile lists without an error and is one of the versions sent;
    the killed studio's job folder is gone."""
    listed = http.get("/api/bodyspeech/profiles").json()["profiles"]
    for item in listed:
        if "error" in item:
            tally.corrupt.append(f"studio profile {item['name']}: {item['error']}")
    names = {p["name"] for p in listed}
    if "take" in names:
        got = http.get("/api/bodyspeech/profiles/take").json()["visemes"]
        if not any(_same_visemes(got, s) for s in sent[-50:]):
            tally.corrupt.append("studio profile 'take' is none of the versions sent")
        else:
            tally.new += 1
    elif sent:
        tally.old += 1  # killed before the first save completed: nothing, as before
    for root in _pending_roots:
        if root.exists():
            tally.corrupt.append(f"the killed studio's folder {root.name} was not swept")
    _pending_roots.clear()


def _same_visemes(got: dict[str, Any], sent: dict[str, Any]) -> bool:
    return got.get("visemes") == sent.get("visemes")


# -- main ---------------------------------------------------------------------------------


def _progress(what: str, tally: Tally) -> None:
    print(f"kill: {what}: {tally.old} old, {tally.new} new, {tally.mid_write} mid-write, "
          f"{len(tally.corrupt)} corrupt", file=sys.stderr, flush=True)  # fmt: skip


def run_kills(
    kills: int,
    *,
    studio_kills: int | None = None,
    seed: int = 0,
    frames: int = 40_000,
    writers: tuple[str, ...] = ("output", "profile"),
) -> dict[str, Any]:
    """``kills`` kills of the CLI writers (in turn) and ``studio_kills`` of the studio."""
    rng = random.Random(seed)
    cli, studio = Tally(), Tally()
    with tempfile.TemporaryDirectory(prefix="cgvr-kill-") as tmp:
        work = Path(tmp)
        chosen = prepare_writers(work, frames, writers)
        for i in range(kills):
            kill_cli(chosen[i % len(chosen)], rng, cli)
            _progress(f"cli kill {i + 1}/{kills}", cli)
        profiles = work / "profiles"
        profiles.mkdir()
        sent: list[dict[str, Any]] = []
        n = kills if studio_kills is None else studio_kills
        for i in range(n):
            kill_studio_once(profiles, rng, studio, sent, run_s=1.5)
            _progress(f"studio kill {i + 1}/{n}", studio)
        if n:
            proc, base = studio_process(workers=1, env={"CGVR_BODYSPEECH_PROFILES": str(profiles)})
            try:
                with httpx.Client(base_url=base, timeout=30) as http:
                    check_listing(http, studio, sent)
                    studio.restarts += 1
            finally:
                kill_studio(proc)
        timing = {w.name: round(w.seconds, 2) for w in chosen}
    return {"cli": cli.to_dict(), "studio": studio.to_dict(), "cli_run_seconds": timing}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--kills", type=int, default=50, help="kills of each kind (default 50)")
    ap.add_argument("--studio-kills", type=int, help="kills of the studio (default: --kills)")
    ap.add_argument("--frames", type=int, default=40_000, help="frames of the BVH converted")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if not 1 <= args.kills <= MAX_KILLS:
        ap.error(f"--kills must be between 1 and {MAX_KILLS}")
    os.environ.setdefault("PYTHONDONTWRITEBYTECODE", "1")
    result = run_kills(args.kills, studio_kills=args.studio_kills, seed=args.seed,
                       frames=args.frames)  # fmt: skip
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for kind in ("cli", "studio"):
            r = result[kind]
            print(f"{kind:>6}: {r['kills']} kills ({r['killed_mid_write']} mid-write), "
                  f"{r['old_version']} old + {r['new_version']} new complete, "
                  f"{r['corrupt']} corrupt, {r['restarts']} restarts")  # fmt: skip
            for s in r["corrupt_samples"]:
                print("   ", s)
    bad = result["cli"]["corrupt"] + result["studio"]["corrupt"]
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
