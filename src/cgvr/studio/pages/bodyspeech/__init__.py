"""Studio page "BodySpeech": the paper's animator's tool (paper 01 §4, Figs. 8 and 9).

Four tabs, as the paper's Unity tool: **New profile** (motion databases incl. uploaded BVH, the
joint-weights grid, the similarity threshold, Generate → graph report and picture; the visemes'
blendshape weights with a live mouth preview; Save), **Load profile**, **Synthesis** (audio,
the two pitch-accent constraints, gesture/face emphasis, a job with progress, then the Fig. 5
view with accents and the selected gestures) and **Player** (the avatar in the shared WebGL2
viewer driven by the audio clock; previous generations; downloads).

Profiles are saved in ``$CGVR_BODYSPEECH_PROFILES`` (default
``$XDG_DATA_HOME/cgvr/bodyspeech/profiles``), one ``.bsprofile`` per name, written atomically
(:func:`cgvr.bodyspeech.save_bodyspeech_profile`): two tabs saving the same name leave the last
save, whole.
"""

from __future__ import annotations

import functools
import io
import os
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import APIRouter, UploadFile
from fastapi.responses import FileResponse, Response
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from cgvr.bodyspeech import (
    SUFFIX,
    BodySpeechParams,
    BodySpeechProfile,
    default_bodyspeech_profile,
    generate,
    list_profile_files,
    make_profile,
    parse_bodyspeech_profile,
    read_bodyspeech_profile,
    save_bodyspeech_profile,
    write_bodyspeech_bvh,
    write_bodyspeech_glb,
    write_face_csv,
    write_timeline,
    write_timeline_png,
)
from cgvr.bodyspeech.profile import check_name
from cgvr.core.audio import load_audio, save_audio
from cgvr.core.errors import CgvrError, InputError
from cgvr.core.exchange.bvh import read_bvh
from cgvr.core.progress import ProgressFn, scaled
from cgvr.face import CATEGORY_NAMES, VOWEL_CATEGORIES, default_profile_dict, profile_from_dict
from cgvr.face.avatar import load_avatar, render_avatar_face
from cgvr.speech import synthesize
from cgvr.studio.jobs import JobNotFound, Jobs
from cgvr.studio.registry import StudioPage
from cgvr.studio.uploads import Uploads, choose_recording, receive_recording

MAX_SECONDS = 300.0
SAMPLE_TEXT = (
    "Speaking avatars need gestures. This system finds the pitch accents in any speech, "
    "and the strongest ones drive the biggest movements."
)

router = APIRouter()

# Poses of recent generations, for GET /pose (what the server computed, to compare with the
# player); keyed by job id, bounded.
_results: OrderedDict[str, Any] = OrderedDict()
_generations: OrderedDict[str, dict] = OrderedDict()
_lock = threading.Lock()
_KEEP = 24


def profiles_dir() -> Path:
    """Where the studio keeps profiles (created on first use)."""
    env = os.environ.get("CGVR_BODYSPEECH_PROFILES")
    if env:
        root = Path(env)
    else:
        data = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
        root = Path(data) / "cgvr" / "bodyspeech" / "profiles"
    root.mkdir(parents=True, exist_ok=True)
    return root


def _profile_path(name: str) -> Path:
    return profiles_dir() / f"{check_name(name)}{SUFFIX}"


def _load_named(name: str | None) -> BodySpeechProfile:
    if not name or name == "default":
        return default_bodyspeech_profile()
    path = _profile_path(name)
    if not path.is_file():
        raise ProfileNotFound(f"no saved profile {name!r}; save it on the New profile tab first")
    return read_bodyspeech_profile(path)


class ProfileNotFound(CgvrError):
    http_status = 404


def _gesture() -> Any:
    from cgvr.bodyspeech.profile import _gesture as g

    return g()


# ----------------------------------------------------------------------------- setup


@router.get("/setup")
def setup() -> dict[str, Any]:
    """What the page's forms need: databases, joints and default weights, visemes, params."""
    av = load_avatar()
    out: dict[str, Any] = {
        "joints": av.skeleton.names,
        "visemes": default_profile_dict(),
        "categories": list(CATEGORY_NAMES),
        "vowel_categories": list(VOWEL_CATEGORIES),
        "params": BodySpeechParams().to_dict(),
        "databases": [],
        "joint_weights": {},
        "threshold": None,
        "gesture_error": None,
    }
    try:
        g = _gesture()
        gp = g.GraphParams()
        out["joint_weights"] = dict(g.default_joint_weights(av.skeleton))
        out["threshold"] = float(gp.threshold)
        for db in g.default_databases():
            out["databases"].append(
                {
                    "name": db.name,
                    "frames": db.motion.num_frames,
                    "seconds": round(db.motion.duration, 1),
                    "phrases": len(db.phrases),
                }
            )
    except CgvrError as exc:
        out["gesture_error"] = str(exc)
    return out


# ----------------------------------------------------------------------------- uploads


@router.post("/bvh")
async def upload_bvh(file: UploadFile, uploads: Uploads) -> dict[str, Any]:
    """A motion database (BVH; typed by content), parsed now so a bad file is refused here."""
    up, motion = await uploads.receive_checked(file, read_bvh, kinds={"bvh"})
    return {
        "upload": up.id,
        "name": up.client_name or up.path.name,
        "frames": motion.num_frames,
        "seconds": round(motion.duration, 2),
        "joints": motion.skeleton.num_joints,
    }


#: What an uploaded gesture annotation may be (typed by content; read by its stored suffix).
ANNOTATION_KINDS = frozenset({"json", "csv"})


@router.post("/annotation")
async def upload_annotation(file: UploadFile, uploads: Uploads) -> dict[str, Any]:
    """A gesture annotation file (cgvr.gesture's documented JSON or CSV) for an uploaded BVH."""
    up, _ = await uploads.receive_checked(
        file, _gesture().read_annotation, kinds=ANNOTATION_KINDS, max_bytes=8 * 1024 * 1024
    )
    return {"upload": up.id, "name": up.client_name or up.path.name}


@router.post("/audio")
async def upload_audio(file: UploadFile, uploads: Uploads) -> dict[str, Any]:
    """A recording (WAV, FLAC or OGG; typed by content), checked to decode and fit the limit."""
    return await receive_recording(
        uploads, file, max_seconds=MAX_SECONDS, verb="animates",
        longer="use `cgvr bodyspeech` for longer files",
    )  # fmt: skip


# ----------------------------------------------------------------------------- graph


class BvhSource(BaseModel):
    upload: str
    annotation: str | None = None


class GraphRequest(BaseModel):
    databases: list[str] = Field(default_factory=list, max_length=16)
    bvh: list[BvhSource] = Field(default_factory=list, max_length=16)
    threshold: float | None = Field(default=None, gt=0, le=100)
    joint_weights: dict[str, float] = Field(default_factory=dict)


@router.post("/graph")
def graph_job(body: GraphRequest, uploads: Uploads, jobs: Jobs) -> dict[str, str]:
    """Build a gesture motion graph (§3.2.1) from the chosen databases: report + picture."""
    if not body.databases and not body.bvh:
        raise InputError("choose at least one motion database (embedded or uploaded BVH)")
    for w in body.joint_weights.values():
        if not (np.isfinite(w) and 0.0 <= w <= 10.0):
            raise InputError("joint weights must be numbers between 0 and 10")
    g = _gesture()
    known = {db.name: db for db in g.default_databases()}
    for name in body.databases:
        if name not in known:
            raise InputError(f"no embedded database {name!r}; choose from {', '.join(known)}")
    pairs = []
    inputs: list[Path] = []
    for src in body.bvh:
        up = uploads.get(src.upload, kinds={"bvh"})
        ann = uploads.get(src.annotation, kinds=ANNOTATION_KINDS) if src.annotation else None
        pairs.append((up.path.name, ann.path.name if ann else None, up.client_name))
        inputs += [up.path] + ([ann.path] if ann else [])
    av_joints = set(load_avatar().skeleton.names)
    weights = {k: float(v) for k, v in body.joint_weights.items()}
    unknown = [k for k in weights if k not in av_joints]
    if unknown:
        raise InputError(f"joint weights name unknown joints: {', '.join(unknown[:5])}")

    def job(progress: ProgressFn, workdir: Path) -> dict[str, Any]:
        progress(0.02, "reading the motion databases")
        dbs = [known[n] for n in body.databases]
        for bvh, ann, shown in pairs:
            dbs.append(g.load_database(workdir / bvh, workdir / ann if ann else None))
            if not dbs[-1].phrases:
                raise InputError(f"{shown}: no gestures were found in this motion")
        kwargs: dict[str, Any] = {}
        if body.threshold is not None:
            kwargs["threshold"] = body.threshold
        if weights:
            kwargs["joint_weights"] = weights  # joints not named keep their defaults
        graph = g.build_motion_graph(
            dbs, g.GraphParams(**kwargs), progress=scaled(progress, 0.1, 0.8)
        )
        progress(0.85, "drawing the graph")
        g.plot_graph(graph, workdir / "graph.png")
        g.save_profile(graph, workdir / "graph.gmg")
        progress(1.0, "done")
        return {
            "report": dict(g.graph_report(graph)),
            "sources": [*body.databases, *[p[2] or p[0] for p in pairs]],
            "outputs": ["graph.png", "graph.gmg"],
        }

    return {"job": jobs.submit(job, title="Building the gesture motion graph", inputs=inputs).id}


# ----------------------------------------------------------------------------- profiles


class SaveRequest(BaseModel):
    name: str = Field(max_length=64)
    graph_job: str | None = None  # a finished /graph job; None = the embedded default graph
    visemes: dict | None = None


def _summary(p: BodySpeechProfile) -> dict[str, Any]:
    return p.to_dict()


@router.post("/profiles")
def save_profile(body: SaveRequest, jobs: Jobs) -> dict[str, Any]:
    """Save (or overwrite: last save wins) the named profile, atomically."""
    name = check_name(body.name)
    if name == "default":
        raise InputError("'default' is the embedded profile; give yours another name")
    graph = None
    sources: list[str] = []
    if body.graph_job:
        job = jobs.get(body.graph_job)
        if job.status != "done" or "graph.gmg" not in job.outputs:
            raise InputError("that graph has not finished building; wait for it, then save")
        graph = job.outputs["graph.gmg"].read_bytes()
        sources = list((job.result or {}).get("sources", []))
    visemes = body.visemes if body.visemes is not None else default_profile_dict()
    profile_from_dict(visemes, source="the visemes")  # refuse bad weights with a message
    prof = make_profile(name, graph, visemes, sources=sources)
    saved = save_bodyspeech_profile(prof, _profile_path(name))
    return _summary(saved)


@router.get("/profiles")
def list_profiles() -> dict[str, Any]:
    """Every saved profile (the default first); unreadable files are listed with their error."""
    items: list[dict[str, Any]] = [{**_summary(default_bodyspeech_profile()), "builtin": True}]
    for path in list_profile_files(profiles_dir()):
        try:
            items.append(_summary(read_bodyspeech_profile(path)))
        except InputError as exc:
            items.append({"name": path.stem, "error": str(exc).replace(str(path), path.name)})
    return {"profiles": items}


@router.get("/profiles/{name}")
def get_profile(name: str) -> dict[str, Any]:
    prof = _load_named(name)
    return {**_summary(prof), "visemes": prof.visemes}


@router.get("/profiles/{name}/file")
def download_profile(name: str) -> FileResponse:
    path = _profile_path(name)
    if not path.is_file():
        raise ProfileNotFound(f"no saved profile {name!r}")
    return FileResponse(path, media_type="application/zip", filename=path.name)


@router.post("/profiles/import")
async def import_profile(file: UploadFile, uploads: Uploads) -> dict[str, Any]:
    """Add a profile file (a .bsprofile, or an older viseme JSON / .gmg, migrated)."""
    up = await uploads.receive(file, kinds={"zip", "json"}, max_bytes=256 * 1024 * 1024)
    try:
        data = up.path.read_bytes()
        stem = Path(up.client_name or "imported").stem

        def parse() -> BodySpeechProfile:
            return parse_bodyspeech_profile(data, source=up.client_name or "the upload",
                                            default_name=stem)  # fmt: skip

        prof = await run_in_threadpool(parse)
        notes = list(prof.notes)
        if prof.name == "default":
            raise InputError("a profile named 'default' cannot replace the embedded one")
        saved = await run_in_threadpool(save_bodyspeech_profile, prof, _profile_path(prof.name))
    finally:
        uploads.discard(up.id)
    return {**_summary(saved), "migration": notes}


class MouthRequest(BaseModel):
    weights: dict[str, float] = Field(default_factory=dict)
    size: int = Field(default=220, ge=64, le=512)


@router.post("/mouth.png")
def mouth_png(body: MouthRequest) -> Response:
    """The avatar's mouth at these blendshape weights (the viseme editor's live preview)."""
    av = load_avatar()
    names = set(av.morph_names)
    bad = [k for k in body.weights if k not in names]
    if bad:
        raise InputError(f"the avatar has no morph {bad[0]!r}")
    if any(not (0.0 <= v <= 1.0) for v in body.weights.values()):
        raise InputError("blendshape weights must be in [0, 1]")
    img = render_avatar_face(av, body.weights, size=body.size)
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return Response(buf.getvalue(), media_type="image/png")


# ----------------------------------------------------------------------------- synthesis


class GenerateRequest(BaseModel):
    upload: str | None = None
    sample: bool = False
    transcript: str | None = Field(default=None, max_length=100_000)
    profile: str | None = Field(default=None, max_length=64)
    strength_threshold: float = Field(default=BodySpeechParams().strength_threshold, ge=0, le=1)
    min_gap: float = Field(default=BodySpeechParams().min_gap, ge=0, le=10)
    gesture_emphasis: float = Field(default=0.0, ge=-1, le=1)
    face_emphasis: float = Field(default=0.0, ge=-1, le=1)
    seed: int = Field(default=0, ge=0, le=2**31)
    fallback: bool = False


def _generation_payload(result: Any, shown: str) -> dict[str, Any]:
    """The job result the page shows: counts, timeline, the jaw curve and the arm motion."""
    k = result.morph_names.index("jawOpen")
    step = max(1, len(result.times) // 2000)
    return {
        "name": shown,
        **result.summary(),
        "accents": [a.to_dict() for a in result.analysis.accents],
        "gestures": [g.to_dict() for g in result.placed],
        "skipped": list(getattr(result.gestures, "skipped", []) or []),
        "jaw": {
            "times": np.round(result.times[::step], 3).tolist(),
            "values": np.round(result.morph_weights[::step, k], 4).tolist(),
        },
        "focus": _focus(),
        "warnings": result.warnings,
    }


_sample_lock = threading.Lock()


@functools.lru_cache(maxsize=1)
def _sample_cached() -> tuple[np.ndarray, int]:
    syn = synthesize(SAMPLE_TEXT)
    x = np.asarray(syn.audio, dtype=np.float32)
    x.setflags(write=False)
    return x, int(syn.sample_rate)


def _sample_audio() -> tuple[np.ndarray, int]:
    """The sample sentence, spoken once per studio: espeak-ng's output varies slightly from
    call to call, and the same request must give the same animation."""
    with _sample_lock:
        return _sample_cached()


def _focus() -> list[float]:
    av = load_avatar()
    head = av.joint_positions[av.skeleton.names.index("Head")]
    return [round(float(x), 4) for x in head]


#: What a generation without a recording is told.
REFUSAL = "choose a recording to upload, or use the sample sentence"


@router.post("/generate")
def generate_job(body: GenerateRequest, uploads: Uploads, jobs: Jobs) -> dict[str, str]:
    """Start a generation: speech → gestures + face → glb, audio, BVH, CSV, timeline, plot."""
    if not body.sample and not body.upload:
        raise InputError(REFUSAL)  # before the profile's errors
    profile = _load_named(body.profile)  # a missing or damaged profile is refused now
    params = BodySpeechParams(
        strength_threshold=body.strength_threshold,
        min_gap=body.min_gap,
        gesture_emphasis=body.gesture_emphasis,
        face_emphasis=body.face_emphasis,
        seed=body.seed,
    ).checked()
    chosen = choose_recording(uploads, body, sample_text=SAMPLE_TEXT, refusal=REFUSAL)
    src, shown, transcript = chosen.src, chosen.shown, chosen.transcript

    def job(progress: ProgressFn, workdir: Path) -> dict[str, Any]:
        if body.sample:
            progress(0.01, "speaking the sample sentence (espeak-ng)")
            x, rate = _sample_audio()
        else:
            progress(0.01, "reading the recording")
            samples, rate = load_audio(workdir / src, mono=True, max_seconds=MAX_SECONDS)
            x = samples[:, 0]
        result = generate(
            x,
            transcript,
            profile,
            params,
            sample_rate=rate,
            fallback_to_recognition=body.fallback,
            progress=scaled(progress, 0.02, 0.85),
        )
        result.analysis.audio = shown
        progress(0.87, "writing the glb, BVH, CSV and timeline")
        stem = "bodyspeech"
        write_bodyspeech_glb(workdir / f"{stem}.glb", result)
        save_audio(workdir / f"{stem}.wav", x, rate)
        write_bodyspeech_bvh(workdir / f"{stem}.bvh", result)
        write_face_csv(workdir / f"{stem}-face.csv", result)
        write_timeline(workdir / f"{stem}-timeline.json", result)
        progress(0.93, "drawing the timeline")
        write_timeline_png(workdir / f"{stem}-timeline.png", result)
        progress(1.0, "done")
        payload = _generation_payload(result, shown)
        result.samples = np.zeros(0, np.float32)  # keep the pose data only
        with _lock:
            _results[workdir.name] = result  # the job's folder is named by its id
            while len(_results) > _KEEP:
                _results.popitem(last=False)
        return {
            **payload,
            "params": params.to_dict(),
            "outputs": [
                f"{stem}.glb",
                f"{stem}.wav",
                f"{stem}.bvh",
                f"{stem}-face.csv",
                f"{stem}-timeline.json",
                f"{stem}-timeline.png",
            ],
        }

    j = jobs.submit(job, title=f"BodySpeech: {shown}", inputs=chosen.inputs)
    with _lock:
        _generations[j.id] = {
            "job": j.id,
            "name": shown,
            "profile": profile.name,
            "params": params.to_dict(),
            "created": j.created,
        }
        while len(_generations) > _KEEP:
            _generations.popitem(last=False)
    return {"job": j.id}


@router.get("/generations")
def generations(jobs: Jobs) -> dict[str, Any]:
    """Previous generations still held by the studio, newest first."""
    out = []
    with _lock:
        items = list(_generations.values())
    for g in reversed(items):
        try:
            job = jobs.get(g["job"])
        except JobNotFound:
            continue
        if job.status == "done":
            out.append({**g, "title": job.title})
    return {"generations": out}


@router.get("/pose")
def pose(job: str, t: float) -> dict[str, Any]:
    """The server's pose of a generation at ``t`` s: joint world matrices (column-major, the
    skeleton's joint order) and the morph weights — to check a player against."""
    with _lock:
        result = _results.get(job)
    if result is None:
        raise JobNotFound(f"no generation {job!r} in memory; generate again")
    if not np.isfinite(t):
        raise InputError("t must be a number of seconds")
    m = result.pose_at(float(t))
    return {
        "t": float(t),
        "joints": result.motion.skeleton.names,
        "matrices": [np.asarray(x.T, dtype=float).ravel().round(6).tolist() for x in m],
        "weights": np.round(result.weights_at(float(t)), 5).tolist(),
    }


PAGE = StudioPage(
    slug="bodyspeech",
    title="BodySpeech",
    summary="The animator's tool of BodySpeech (paper 01 §4): gesture graph and visemes profiles, "
    "speech-driven gestures and emphatic lip sync on a 3D avatar, played with the audio.",
    router=router,
    static_dir=Path(__file__).parent / "static",
    order=14,
)

__all__ = ["PAGE", "profiles_dir", "router"]
