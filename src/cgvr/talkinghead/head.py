"""Heads: the default avatar's head, users' COLLADA/glTF/meta heads, and the paper's loader.

Paper 02 §2: the app loads the base model first, and a parallel thread loads the meta-files of
the other expressions, which are then cached in a key-map — halving start-up. :class:`MetaLibrary`
does that: :meth:`MetaLibrary.open` returns as soon as the base is parsed; variants (diffs) are
rebuilt in a background thread and :meth:`MetaLibrary.get` waits (on a condition variable) only
for the one asked for, if it is not there yet.

The out-of-the-box head is generated, not copied: the default avatar of :mod:`cgvr.face`
(:func:`cgvr.face.avatar.load_avatar`) cut at the neck, and its variants are that head with
morphs applied (:data:`DEFAULT_VARIANTS`: blink, brows, yawn and the ten Preston Blair mouths
of Fig. 3), written as diffs against the base.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from cgvr.core.errors import InputError
from cgvr.core.io import write_text_atomic
from cgvr.core.mesh import Mesh, MorphTarget
from cgvr.talkinghead.meta import (
    MetaModel,
    apply_diff,
    diff_meta,
    format_meta,
    mesh_to_meta,
    read_meta,
)
from cgvr.talkinghead.visemes import PRESTON_BLAIR_SHAPES, preston_blair_viseme

#: Expressions of the generated head (morph weights on the avatar's ARKit morphs).
DEFAULT_VARIANTS: dict[str, dict[str, float]] = {
    "blink": {"eyeBlinkLeft": 1.0, "eyeBlinkRight": 1.0},
    "brows": {"browInnerUp": 1.0, "browOuterUpLeft": 0.7, "browOuterUpRight": 0.7},
    "yawn": {"jawOpen": 0.8, "eyeBlinkLeft": 0.5, "eyeBlinkRight": 0.5},
} | {f"mouth_{k}": dict(v) for k, v in PRESTON_BLAIR_SHAPES.items() if v}


@dataclass
class HeadModel:
    """A head to animate: meshes with named morph targets (the profile maps visemes onto
    these names), and where it came from."""

    name: str
    meshes: list[Mesh]
    source: str = ""
    focus: tuple[float, float, float] = (0.0, 0.0, 0.0)  # where a camera should look
    radius: float = 0.15

    @property
    def morph_names(self) -> list[str]:
        seen: list[str] = []
        for m in self.meshes:
            for t in m.morph_targets:
                if t.name not in seen:
                    seen.append(t.name)
        return seen

    def posed(self, weights: dict[str, float]) -> list[np.ndarray]:
        """Every mesh's positions at the given morph weights."""
        out = []
        for m in self.meshes:
            p = m.positions.copy()
            for t in m.morph_targets:
                w = float(weights.get(t.name, 0.0))
                if w:
                    p += w * t.position_deltas
            out.append(p)
        return out


@lru_cache(maxsize=4)
def default_head(morphs: tuple[str, ...] | None = None) -> HeadModel:
    """The default avatar cut at the neck: the skin above the chin-neck line, eyes, teeth and
    tongue, with its morphs (``morphs``: only these, in this order; default all 67)."""
    from cgvr.face.avatar import load_avatar

    av = load_avatar()
    mesh = av.mesh
    head = av.joint_positions[av.skeleton.names.index("Head")]
    pos = mesh.positions
    keep_v = pos[:, 1] > head[1] - 0.07
    tri = mesh.triangles[keep_v[mesh.triangles].all(axis=1)]
    used = np.unique(tri)
    remap = np.full(len(pos), -1, np.int64)
    remap[used] = np.arange(len(used))
    names = [t.name for t in mesh.morph_targets]
    order = list(morphs) if morphs is not None else names
    missing = [n for n in order if n not in names]
    if missing:
        raise InputError(f"the default head has no morph(s) {', '.join(missing)}")
    targets = [
        MorphTarget(n, mesh.morph_targets[names.index(n)].position_deltas[used]) for n in order
    ]
    cut = Mesh(
        "head",
        pos[used],
        remap[tri],
        colors=None if mesh.colors is None else mesh.colors[used],
        morph_targets=targets,
        material=mesh.material,
    )
    lo, hi = cut.positions.min(0), cut.positions.max(0)
    focus = tuple(float(x) for x in (lo + hi) / 2)
    return HeadModel(
        "default head",
        [cut],
        "cgvr.face default avatar",
        focus,  # type: ignore[arg-type]
        float(np.linalg.norm(hi - lo) / 2),
    )


def head_variant(head: HeadModel, weights: dict[str, float], name: str) -> MetaModel:
    """The head with morphs applied, as a meta-file (a variant for :func:`diff_meta`)."""
    meshes = [
        Mesh(m.name, p, m.triangles, colors=m.colors)
        for m, p in zip(head.meshes, head.posed(weights), strict=True)
    ]
    meta = mesh_to_meta(meshes[0], name)
    for m in meshes[1:]:
        meta.objects += mesh_to_meta(m, name).objects
    return meta


#: Idle curves of :func:`cgvr.face.idle_behaviour` that drive expression variants.
IDLE_VARIANTS = {"blink": "eyeBlinkLeft", "brows": "browInnerUp", "yawn": "jawOpen"}


def variant_profile(variants: list[str]) -> dict:
    """A viseme profile (cgvr.face's JSON) for a head whose expressions are meta-file variants
    (the paper's frame-based replacement): every Table-1 viseme shows the ``mouth_<shape>``
    variant of its Preston Blair shape (Fig. 3) at full weight; silence shows the base."""
    from cgvr.core.io import writer_tag
    from cgvr.face import normalize_phone
    from cgvr.face.profile import CATEGORY_NAMES, PROFILE_FORMAT, PROFILE_VERSION
    from cgvr.speech import TABLE1_CATEGORIES

    visemes: dict[str, dict] = {}
    for name, symbols in zip(CATEGORY_NAMES, TABLE1_CATEGORIES, strict=True):
        shape = preston_blair_viseme(normalize_phone(symbols[0])[0])
        v = f"mouth_{shape}"
        visemes[name] = {"neutral": {v: 1.0} if v in variants else {}}
    return {
        "format": PROFILE_FORMAT,
        "version": PROFILE_VERSION,
        "written_by": writer_tag(),
        "blendshapes": list(variants),
        "visemes": visemes,
    }


def write_default_head(
    folder: str | os.PathLike[str], variants: list[str] | None = None
) -> dict[str, object]:
    """Write ``base.meta``, one diff per :data:`DEFAULT_VARIANTS` entry (or the ``variants``
    named) and ``profile.json`` (:func:`variant_profile`) into ``folder``."""
    names = list(DEFAULT_VARIANTS) if variants is None else list(variants)
    unknown = [n for n in names if n not in DEFAULT_VARIANTS]
    if unknown:
        raise InputError(
            f"no default variant {', '.join(unknown)}; there are {', '.join(DEFAULT_VARIANTS)}"
        )
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    head = default_head()
    base = head_variant(head, {}, "default-head.base")
    base_text = format_meta(base)
    write_text_atomic(out / "base.meta", base_text)
    files = {"base": {"file": "base.meta", "bytes": len(base_text.encode())}}
    for name in names:
        var = head_variant(head, DEFAULT_VARIANTS[name], name)
        text = diff_meta(base, var, "base.meta")
        full = len(format_meta(var).encode())
        write_text_atomic(out / f"{name}.meta", text)
        files[name] = {"file": f"{name}.meta", "bytes": len(text.encode()), "full_bytes": full}
    write_text_atomic(out / "profile.json", json.dumps(variant_profile(names), indent=1))
    return {
        "folder": str(out),
        "files": files,
        "profile": "profile.json",
        "vertices": base.vertex_count,
        "triangles": base.triangle_count,
    }


@dataclass
class LoadTimes:
    """Start-up measurements (seconds): base ready, all variants ready."""

    base: float = 0.0
    all_variants: float = 0.0
    background: bool = True


@dataclass
class MetaLibrary:
    """Base model + variants cached by name (the paper's key-map), loaded in the background."""

    base: MetaModel
    variants: dict[str, MetaModel] = field(default_factory=dict)
    pending: list[str] = field(default_factory=list)
    errors: dict[str, str] = field(default_factory=dict)
    times: LoadTimes = field(default_factory=LoadTimes)
    _cond: threading.Condition = field(default_factory=threading.Condition, repr=False)
    _thread: threading.Thread | None = field(default=None, repr=False)

    @classmethod
    def open(
        cls,
        base_path: str | os.PathLike[str],
        variant_paths: list[str | os.PathLike[str]] | None = None,
        *,
        background: bool = True,
        on_loaded: Callable[[str], None] | None = None,
    ) -> MetaLibrary:
        """Load the base now; the variants (default: every other ``*.meta`` next to it) in a
        background thread (or right here with ``background=False``, for comparison)."""
        t0 = time.perf_counter()
        base_p = Path(base_path)
        base = read_meta(base_p)
        if base.base is not None:
            raise InputError(f"{base_p} is a diff, not a base model")
        if variant_paths is None:
            variant_paths = sorted(p for p in base_p.parent.glob("*.meta") if p != base_p)
        lib = cls(base, pending=[Path(p).stem for p in variant_paths])
        lib.times.background = background
        lib.times.base = time.perf_counter() - t0
        paths = [Path(p) for p in variant_paths]

        def load_all() -> None:
            for p in paths:
                try:
                    var = apply_diff(base, read_meta(p))
                    err = None
                except Exception as exc:  # reported per variant; the base still works
                    var, err = None, f"{type(exc).__name__}: {exc}"
                with lib._cond:
                    if var is not None:
                        lib.variants[p.stem] = var
                    else:
                        lib.errors[p.stem] = err or "failed"
                    lib.pending.remove(p.stem)
                    lib._cond.notify_all()
                if on_loaded:
                    on_loaded(p.stem)
            lib.times.all_variants = time.perf_counter() - t0

        if background:
            lib._thread = threading.Thread(target=load_all, name="meta-variants", daemon=True)
            lib._thread.start()
        else:
            load_all()
        return lib

    def get(self, name: str, timeout: float | None = 30.0) -> MetaModel:
        """A variant by name, waiting for the background loader if it is still coming."""
        if name in ("base", ""):
            return self.base
        with self._cond:
            ok = self._cond.wait_for(
                lambda: name in self.variants or name in self.errors or name not in self.pending,
                timeout,
            )
            if name in self.variants:
                return self.variants[name]
            if name in self.errors:
                raise InputError(f"variant {name!r} could not be loaded: {self.errors[name]}")
            if not ok:
                raise TimeoutError(f"variant {name!r} is still loading")
        raise InputError(
            f"no variant named {name!r}; loaded: {', '.join(sorted(self.variants)) or '(none)'}"
        )

    def wait(self, timeout: float | None = 60.0) -> None:
        """Until every variant is loaded (or failed)."""
        if self._thread is not None:
            self._thread.join(timeout)

    def head(self) -> HeadModel:
        """The library as a :class:`HeadModel`: one morph target per variant (variant minus
        base), so a profile can name variants as it names morphs."""
        self.wait()
        meshes = []
        for o in self.base.objects:
            targets = []
            for name, v in self.variants.items():
                try:
                    vo = v.object(o.name)
                except KeyError:
                    continue
                if vo.vertices.shape == o.vertices.shape:
                    targets.append(MorphTarget(name, vo.vertices.astype(np.float64) - o.vertices))
            m = o.to_mesh()
            m.morph_targets = targets
            meshes.append(m)
        lo = np.min([m.positions.min(0) for m in meshes], axis=0)
        hi = np.max([m.positions.max(0) for m in meshes], axis=0)
        return HeadModel(
            self.base.source,
            meshes,
            self.base.source,
            tuple(float(x) for x in (lo + hi) / 2),  # type: ignore[arg-type]
            float(np.linalg.norm(hi - lo) / 2),
        )


def load_head(path: str | os.PathLike[str]) -> HeadModel:
    """A user's head: ``.dae``/``.zae`` (its morph targets), ``.glb`` (its morph targets) or a
    base ``.meta`` (the variants next to it become morphs)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    ext = p.suffix.lower()
    if ext == ".meta":
        return MetaLibrary.open(p).head()
    if ext in (".dae", ".zae"):
        from cgvr.collada import load_collada, skin

        model = load_collada(p)
        meshes = []
        for i, cm in enumerate(model.meshes):
            pos = skin(model, None, i, morph_weights=np.zeros(len(cm.morph_names)))
            targets = []
            for k, n in enumerate(cm.morph_names):
                w = np.zeros(len(cm.morph_names))
                w[k] = 1.0
                targets.append(MorphTarget(n, skin(model, None, i, morph_weights=w) - pos))
            rgba = np.tile(cm.material.diffuse, (len(pos), 1))
            meshes.append(
                Mesh(cm.name, pos, cm.indices, colors=np.clip(rgba, 0, 1), morph_targets=targets)
            )
    elif ext == ".glb":
        meshes = _glb_meshes(p)
    else:
        raise InputError(f"{p}: a head is a .dae, .zae, .glb or base .meta file")
    if not meshes:
        raise InputError(f"{p}: the file has no mesh")
    lo = np.min([m.positions.min(0) for m in meshes], axis=0)
    hi = np.max([m.positions.max(0) for m in meshes], axis=0)
    return HeadModel(
        p.stem,
        meshes,
        str(p),
        tuple(float(x) for x in (lo + hi) / 2),  # type: ignore[arg-type]
        float(np.linalg.norm(hi - lo) / 2),
    )


def _glb_meshes(path: Path) -> list[Mesh]:
    from cgvr.core.exchange.gltf import read_glb

    doc = read_glb(path)
    meshes = getattr(doc, "meshes", None)
    if meshes is None:
        raise InputError(f"{path}: could not read meshes from this glb")
    return list(meshes)


__all__ = [
    "DEFAULT_VARIANTS",
    "IDLE_VARIANTS",
    "HeadModel",
    "LoadTimes",
    "MetaLibrary",
    "default_head",
    "head_variant",
    "load_head",
    "variant_profile",
    "write_default_head",
]
