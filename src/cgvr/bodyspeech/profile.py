"""BodySpeech profiles (paper 01 §4): one file bundling what the animator's tool configures.

The paper's tool saves a *profile*: the gesture motion graph built on the "New profile" screen
(Fig. 8) and the customized visemes (§3.2.2), so that "Load profile" brings both back. Here a
profile is a ZIP file (``.bsprofile``) holding

* ``bodyspeech.json`` — the manifest: ``format`` = ``"cgvr-bodyspeech-profile"``,
  ``version`` (:data:`PROFILE_VERSION`), ``name``, ``revision`` (bumped on every save),
  ``saved_at``, ``gesture`` (``{"source": "default"}`` for the embedded graph, or
  ``{"source": "bundled", "file": "graph.gmg", "sha256": ..., "report": {...}}``), ``sources``
  and optional ``synthesis`` defaults;
* ``graph.gmg`` — the graph as :func:`cgvr.gesture.save_profile` writes it (only when bundled);
* ``visemes.json`` — the viseme profile as :func:`cgvr.face.load_profile` reads it.

Older inputs are migrated on load, never silently misread: before profiles existed, the two
halves were separate files (a viseme profile JSON from ``cgvr face profile``, a ``.gmg`` from
``cgvr gesture graph``); either one alone loads as a profile with the default for the other
half. A manifest version newer than this cgvr knows is refused with a message saying so.

Saving is atomic (the whole ZIP is built in memory, then renamed over the target), so two tabs
saving the same profile leave one complete file — the last save wins — never a mixture.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import re
import tempfile
import threading
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from cgvr.core.errors import FileFormatError, InputError
from cgvr.core.io import ZIP_ERRORS, read_bytes_limited, write_bytes_atomic
from cgvr.face import VisemeProfile, default_profile_dict, profile_from_dict

FORMAT = "cgvr-bodyspeech-profile"
#: The manifest version this cgvr writes and reads.
PROFILE_VERSION = 1
#: File name extension of profiles.
SUFFIX = ".bsprofile"
#: Largest profile file read (a bundled graph holds its motion data).
MAX_PROFILE_BYTES = 256 * 1024 * 1024
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_save_lock = threading.Lock()


def check_name(name: str) -> str:
    """A profile name: letters, digits, ``_ . -``, no spaces (as the paper's tool asks)."""
    name = str(name).strip()
    if not _NAME_RE.match(name):
        raise InputError(
            f"profile name {name!r} is not usable: use 1-64 letters, digits, '_', '.' or '-' "
            "(no spaces), starting with a letter or digit"
        )
    return name


@dataclass
class BodySpeechProfile:
    """A gesture graph (bundled ``.gmg`` bytes, or None = the embedded default) + visemes."""

    name: str = "default"
    graph_bytes: bytes | None = None
    visemes: dict = field(default_factory=default_profile_dict)
    graph_report: dict | None = None
    sources: list[str] = field(default_factory=list)
    synthesis: dict = field(default_factory=dict)
    revision: int = 0
    saved_at: str | None = None
    version: int = PROFILE_VERSION
    notes: list[str] = field(default_factory=list)  # what a migration did

    def __post_init__(self) -> None:
        self.name = check_name(self.name)
        self.viseme_profile()  # refuse bad visemes now, not at synthesis time

    @property
    def uses_default_graph(self) -> bool:
        return self.graph_bytes is None

    @property
    def graph_sha256(self) -> str | None:
        return None if self.graph_bytes is None else hashlib.sha256(self.graph_bytes).hexdigest()

    def viseme_profile(self) -> VisemeProfile:
        """The checked viseme profile (FileFormatError naming the defect otherwise)."""
        return profile_from_dict(self.visemes, source=f"profile {self.name!r} visemes")

    def graph(self) -> Any:
        """The :class:`cgvr.gesture.MotionGraph` (cached per graph content)."""
        return _graph_of(self.graph_bytes)

    def to_dict(self) -> dict:
        """A JSON summary (what ``cgvr bodyspeech-profile show`` and the studio display)."""
        return {
            "name": self.name,
            "version": self.version,
            "revision": self.revision,
            "saved_at": self.saved_at,
            "gesture": "default" if self.graph_bytes is None else "bundled",
            "graph_sha256": self.graph_sha256,
            "graph_bytes": 0 if self.graph_bytes is None else len(self.graph_bytes),
            "graph_report": self.graph_report,
            "sources": self.sources,
            "synthesis": self.synthesis,
            "blendshapes": len(self.visemes.get("blendshapes", [])),
            "notes": self.notes,
        }


def default_bodyspeech_profile() -> BodySpeechProfile:
    """The embedded defaults: the synthetic gesture library's graph and the default visemes."""
    return BodySpeechProfile(name="default")


def make_profile(
    name: str,
    graph: Any = None,
    visemes: VisemeProfile | dict | None = None,
    *,
    sources: list[str] | None = None,
    synthesis: dict | None = None,
) -> BodySpeechProfile:
    """A profile from a MotionGraph (bundled via :func:`cgvr.gesture.save_profile`), a ``.gmg``
    path or its bytes, or None for the default graph; visemes as a profile or its document."""
    graph_bytes: bytes | None
    report = None
    if graph is None:
        graph_bytes = None
    elif isinstance(graph, bytes | bytearray):
        graph_bytes = bytes(graph)
    elif isinstance(graph, str | os.PathLike):
        graph_bytes = read_bytes_limited(graph, MAX_PROFILE_BYTES)
    else:
        graph_bytes = graph_to_bytes(graph)
    if graph_bytes is not None:
        g = _graph_of(graph_bytes)
        report = _report(g)
        if sources is None:
            sources = [str(s) for s in (getattr(g, "sources", None) or [])]
    if isinstance(visemes, VisemeProfile):
        doc = dict(visemes.raw) if visemes.raw else default_profile_dict()
    elif visemes is None:
        doc = default_profile_dict()
    else:
        doc = dict(visemes)
    return BodySpeechProfile(
        name=name,
        graph_bytes=graph_bytes,
        visemes=doc,
        graph_report=report,
        sources=list(sources or []),
        synthesis=dict(synthesis or {}),
    )


# ----------------------------------------------------------------------------- gesture graph

_graph_cache: dict[str | None, Any] = {}
_graph_lock = threading.Lock()


def _gesture() -> Any:
    """``cgvr.gesture``, or an InputError-free failure that names the missing part."""
    try:
        import cgvr.gesture as gesture
    except ImportError as exc:  # the gesture package is a sibling system
        from cgvr.core.errors import MissingDependencyError

        raise MissingDependencyError(
            "the gesture system (cgvr.gesture)", f"it failed to import ({exc})"
        ) from exc
    return gesture


def graph_to_bytes(graph: Any) -> bytes:
    """A MotionGraph as ``.gmg`` bytes (through :func:`cgvr.gesture.save_profile`)."""
    gesture = _gesture()
    with tempfile.TemporaryDirectory(prefix="cgvr-bs-") as tmp:
        path = Path(tmp) / "graph.gmg"
        gesture.save_profile(graph, path)
        return path.read_bytes()


def _graph_of(data: bytes | None) -> Any:
    key = None if data is None else hashlib.sha256(data).hexdigest()
    with _graph_lock:
        if key in _graph_cache:
            return _graph_cache[key]
    gesture = _gesture()
    if data is None:
        graph = gesture.default_graph()
    else:
        with tempfile.TemporaryDirectory(prefix="cgvr-bs-") as tmp:
            path = Path(tmp) / "graph.gmg"
            path.write_bytes(data)
            graph = gesture.load_profile(path)
    with _graph_lock:
        if len(_graph_cache) > 8:
            _graph_cache.clear()
        _graph_cache[key] = graph
    return graph


def _report(graph: Any) -> dict | None:
    try:
        return dict(_gesture().graph_report(graph))
    except Exception:  # a report is a convenience; the graph itself loaded
        return None


# ----------------------------------------------------------------------------- file format


def profile_bytes(profile: BodySpeechProfile) -> bytes:
    """The profile as the ZIP document described in the module docstring."""
    gesture: dict[str, Any] = {"source": "default"}
    if profile.graph_bytes is not None:
        gesture = {
            "source": "bundled",
            "file": "graph.gmg",
            "sha256": profile.graph_sha256,
            "report": profile.graph_report,
        }
    manifest = {
        "format": FORMAT,
        "version": PROFILE_VERSION,
        "name": profile.name,
        "revision": profile.revision,
        "saved_at": profile.saved_at,
        "gesture": gesture,
        "visemes": "visemes.json",
        "sources": profile.sources,
        "synthesis": profile.synthesis,
    }
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("bodyspeech.json", json.dumps(manifest, indent=2))
        z.writestr("visemes.json", json.dumps(profile.visemes, indent=2))
        if profile.graph_bytes is not None:
            z.writestr("graph.gmg", profile.graph_bytes)
    return buf.getvalue()


#: A temporary file of :func:`cgvr.core.io.atomic_write` older than this (seconds, by its last
#: write) is the leftover of a killed save, not a save in progress (one takes milliseconds).
STALE_PART_SECONDS = 60.0


def sweep_stale_parts(
    folder: str | os.PathLike[str], max_age: float = STALE_PART_SECONDS
) -> list[Path]:
    """Remove the ``.<name>.bsprofile.<random>.part`` files a kill -9 left mid-save.

    Only that pattern (what ``atomic_write`` names its temporary beside a profile) and only
    those whose last write is older than ``max_age`` seconds: a save still running is kept.
    Returns what was removed; a file that vanishes meanwhile (another sweeper) is skipped.
    """
    root = Path(folder)
    removed: list[Path] = []
    if not root.is_dir():
        return removed
    now = time.time()
    for p in root.glob(f".*{SUFFIX}.*.part"):
        try:
            if p.is_file() and not p.is_symlink() and now - p.stat().st_mtime > max_age:
                p.unlink()
                removed.append(p)
        except FileNotFoundError:
            continue
    return removed


def list_profile_files(folder: str | os.PathLike[str]) -> list[Path]:
    """The ``*.bsprofile`` files of a profiles folder, sorted, after sweeping stale ``.part``
    leftovers (:func:`sweep_stale_parts`): what a listing of saved profiles should show."""
    root = Path(folder)
    sweep_stale_parts(root)
    return sorted(p for p in root.glob(f"*{SUFFIX}") if p.is_file())


def save_bodyspeech_profile(
    profile: BodySpeechProfile, path: str | os.PathLike[str]
) -> BodySpeechProfile:
    """Write ``profile`` atomically; returns it with the new ``revision`` and ``saved_at``.

    The revision is one more than the file's current one (if any), so the last save wins and
    a reader can tell saves apart; a concurrent save never leaves a partial or mixed file.
    """
    target = Path(path)
    with _save_lock:
        revision = profile.revision
        if target.is_file():
            with contextlib.suppress(InputError):  # an unreadable old file is replaced
                revision = max(revision, read_bodyspeech_profile(target).revision)
        saved = replace(
            profile,
            revision=revision + 1,
            saved_at=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            version=PROFILE_VERSION,
            notes=[],
        )
        write_bytes_atomic(target, profile_bytes(saved))
    with contextlib.suppress(OSError):  # tidying up never fails a save that succeeded
        sweep_stale_parts(target.parent)
    return saved


def read_bodyspeech_profile(path: str | os.PathLike[str]) -> BodySpeechProfile:
    """Read a profile file, migrating the older forms (see the module docstring)."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such profile; make one with `cgvr bodyspeech-profile new`")
    data = read_bytes_limited(p, MAX_PROFILE_BYTES)
    return parse_bodyspeech_profile(data, source=str(p), default_name=p.stem)


def parse_bodyspeech_profile(
    data: bytes, *, source: str = "<profile>", default_name: str = "profile"
) -> BodySpeechProfile:
    """Parse profile bytes: a current ZIP profile, or an older viseme JSON / ``.gmg``."""
    if not data:
        raise FileFormatError("the profile file is empty", path=source)
    name = _safe_default_name(default_name)
    if data[:4] == b"PK\x03\x04":
        return _from_zip(data, source)
    text = data.lstrip(b"\xef\xbb\xbf \t\r\n")
    if text[:1] == b"{":
        try:
            doc = json.loads(data.decode("utf-8-sig"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise FileFormatError(f"not valid JSON ({exc})", path=source) from None
        fmt = doc.get("format") if isinstance(doc, dict) else None
        if fmt == "cgvr-viseme-profile":
            prof = BodySpeechProfile(name=name, visemes=doc)
            prof.version = 0
            prof.notes.append(
                "migrated: a viseme profile from `cgvr face profile` (before profiles bundled "
                "both halves); the gesture graph is the embedded default"
            )
            return prof
        if fmt == FORMAT:
            raise FileFormatError(
                "a BodySpeech manifest on its own; a profile is the .bsprofile ZIP that holds "
                "the manifest with its visemes.json (and graph.gmg): load that file",
                path=source,
            )
        # anything else JSON: maybe the gesture system's .gmg is JSON; let it judge
    from cgvr.core.errors import MissingDependencyError

    try:
        g = _graph_of(bytes(data))
    except (InputError, MissingDependencyError) as exc:
        raise FileFormatError(
            "neither a BodySpeech profile (.bsprofile), a viseme profile JSON nor a gesture "
            f"graph (.gmg): {exc}",
            path=source,
        ) from None
    prof = BodySpeechProfile(
        name=name,
        graph_bytes=bytes(data),
        graph_report=_report(g),
        sources=[str(s) for s in (getattr(g, "sources", None) or [])],
    )
    prof.version = 0
    prof.notes.append(
        "migrated: a gesture graph (.gmg) from `cgvr gesture graph` (before profiles bundled "
        "both halves); the visemes are the defaults"
    )
    return prof


def _safe_default_name(stem: str) -> str:
    cleaned = re.sub(r"[^A-Za-z0-9_.-]+", "_", stem).strip("._-")[:64]
    return cleaned or "profile"


def _from_zip(data: bytes, source: str) -> BodySpeechProfile:
    try:
        return _read_zip(data, source)
    except InputError:
        raise
    except ZIP_ERRORS as exc:
        raise FileFormatError(
            f"a damaged ZIP, not a readable profile ({exc})", path=source
        ) from None


def _read_zip(data: bytes, source: str) -> BodySpeechProfile:
    z = zipfile.ZipFile(io.BytesIO(data))
    names = set(z.namelist())
    with z:
        if "bodyspeech.json" not in names:
            raise FileFormatError(
                "a ZIP without bodyspeech.json: not a BodySpeech profile", path=source
            )
        manifest = _json_member(z, "bodyspeech.json", source)
        if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
            raise FileFormatError(f"bodyspeech.json is not a {FORMAT} manifest", path=source)
        version = manifest.get("version")
        if not isinstance(version, int) or isinstance(version, bool):
            raise FileFormatError("the manifest has no integer 'version'", path=source)
        if version > PROFILE_VERSION:
            raise FileFormatError(
                f"profile version {version} was written by a newer cgvr; this one reads "
                f"versions up to {PROFILE_VERSION}: upgrade cgvr to load it",
                path=source,
            )
        notes: list[str] = []
        while version < PROFILE_VERSION:
            step = MIGRATIONS.get(version)
            if step is None:
                raise FileFormatError(
                    f"profile version {version} cannot be migrated to version "
                    f"{PROFILE_VERSION} (no migration exists for it); make the profile again",
                    path=source,
                )
            manifest, note = step(manifest)
            notes.append(note)
            version = int(manifest["version"])
        visemes = _json_member(z, str(manifest.get("visemes", "visemes.json")), source)
        gesture = manifest.get("gesture", {"source": "default"})
        graph_bytes = None
        if not isinstance(gesture, dict) or gesture.get("source") not in ("default", "bundled"):
            raise FileFormatError("manifest 'gesture' must say 'default' or 'bundled'", path=source)
        if gesture["source"] == "bundled":
            member = str(gesture.get("file", "graph.gmg"))
            if member not in names:
                raise FileFormatError(f"the bundled graph {member} is missing", path=source)
            graph_bytes = z.read(member)
            want = gesture.get("sha256")
            if want and hashlib.sha256(graph_bytes).hexdigest() != want:
                raise FileFormatError(
                    f"{member} does not match its checksum: the file is damaged", path=source
                )
        name = manifest.get("name", "profile")
        try:
            prof = BodySpeechProfile(
                name=str(name),
                graph_bytes=graph_bytes,
                visemes=visemes,
                graph_report=gesture.get("report"),
                sources=[str(s) for s in manifest.get("sources", [])],
                synthesis=dict(manifest.get("synthesis") or {}),
                revision=int(manifest.get("revision", 0)),
                saved_at=manifest.get("saved_at"),
            )
        except FileFormatError:
            raise
        except InputError as exc:
            raise FileFormatError(str(exc), path=source) from None
        prof.notes.extend(notes)
        return prof


def _json_member(z: zipfile.ZipFile, member: str, source: str) -> Any:
    try:
        raw = z.read(member)
    except KeyError:
        raise FileFormatError(f"{member} is missing from the profile", path=source) from None
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FileFormatError(f"{member} is not valid JSON ({exc})", path=source) from None


#: ``version -> (manifest) -> (manifest of version + 1, note)``; one entry per format change.
MIGRATIONS: dict[int, Callable[[dict], tuple[dict, str]]] = {}


__all__ = [
    "FORMAT",
    "MIGRATIONS",
    "PROFILE_VERSION",
    "STALE_PART_SECONDS",
    "SUFFIX",
    "BodySpeechProfile",
    "check_name",
    "default_bodyspeech_profile",
    "graph_to_bytes",
    "list_profile_files",
    "make_profile",
    "parse_bodyspeech_profile",
    "profile_bytes",
    "read_bodyspeech_profile",
    "save_bodyspeech_profile",
    "sweep_stale_parts",
]
