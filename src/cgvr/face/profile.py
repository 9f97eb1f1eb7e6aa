"""Viseme profiles (paper 01 §3.2.2, Table 1): visemes as weighted blendshape combinations.

A profile is data — a JSON file a user edits — holding

* ``blendshapes``: the morph names the visemes combine (ARKit names by default, the names the
  avatars of the shared data and most engines carry);
* ``visemes``: one entry per Table-1 category (the 15 MRPA groups of :mod:`cgvr.speech.phones`),
  each ``{"neutral": {morph: weight}}``; the categories holding vowels also have ``"low"`` and
  ``"high"`` emphatic forms (§3.2.2: the jaw lowers more on stressed syllables, Fig. 4);
* ``dominance``: per category ``{"alpha", "theta"}`` for the dominance-function coarticulation
  (Cohen & Massaro 1993) — lips that must close (/p b m/, /f v/) dominate their neighbours;
* ``oculus`` and ``rhubarb``: ARPAbet phone → Oculus/OpenXR viseme and Rhubarb mouth shape;
  ``"next"`` means "take the following phone's shape" (/h/ is shaped by its vowel).

:func:`default_profile` is built in; :func:`load_profile` reads a file and checks it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cgvr.core.errors import FileFormatError, InputError
from cgvr.core.io import read_text_limited, version_problem, writer_tag
from cgvr.speech.phones import (
    ARPABET_CONSONANTS,
    ARPABET_VOWELS,
    SILENCE,
    TABLE1_CATEGORIES,
    category,
    is_vowel,
)

#: The Oculus/OpenXR (OVRLipSync) 15 visemes, in their standard order.
OCULUS_VISEMES: tuple[str, ...] = (
    "sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh", "ou",
)  # fmt: skip

#: Rhubarb Lip Sync's mouth shapes: six basic (A–F), three extended (G, H, X = idle/silence).
RHUBARB_SHAPES: tuple[str, ...] = ("A", "B", "C", "D", "E", "F", "G", "H", "X")

#: A readable name per Table-1 category (its symbols joined), in Table-1 order.
CATEGORY_NAMES: tuple[str, ...] = tuple("_".join(c) for c in TABLE1_CATEGORIES)

#: Categories that hold at least one vowel: these get the low/high emphatic forms.
VOWEL_CATEGORIES: tuple[int, ...] = tuple(
    i for i, cat in enumerate(TABLE1_CATEGORIES) if any(s.upper() in ARPABET_VOWELS for s in cat)
)

#: Mouth blendshapes (ARKit names) used by the default visemes, then the idle-behaviour ones.
MOUTH_SHAPES: tuple[str, ...] = (
    "jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthSmileLeft", "mouthSmileRight",
    "mouthStretchLeft", "mouthStretchRight", "mouthRollLower", "mouthRollUpper",
    "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthUpperUpLeft", "mouthUpperUpRight", "tongueOut",
)  # fmt: skip
IDLE_SHAPES: tuple[str, ...] = (
    "eyeBlinkLeft", "eyeBlinkRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
)  # fmt: skip


def _lr(**w: float) -> dict[str, float]:
    """Expand ``mouthSmile=0.3`` into the Left/Right pair (visemes are symmetric)."""
    out: dict[str, float] = {}
    for k, v in w.items():
        if k in ("mouthSmile", "mouthStretch", "mouthPress", "mouthLowerDown", "mouthUpperUp"):
            out[k + "Left"] = v
            out[k + "Right"] = v
        else:
            out[k] = v
    return out


def _default_visemes() -> dict[str, dict[str, dict[str, float]]]:
    v = {
        # 0 pau: rest
        0: {"neutral": {}},
        # 1 ae ax ah aa: open vowels
        1: {
            "low": _lr(jawOpen=0.32, mouthLowerDown=0.15, mouthStretch=0.05),
            "neutral": _lr(jawOpen=0.55, mouthLowerDown=0.3, mouthStretch=0.1),
            "high": _lr(jawOpen=0.85, mouthLowerDown=0.5, mouthStretch=0.15),
        },
        # 2 ao y iy ih ay aw: spread front vowels (the paper's grouping)
        2: {
            "low": _lr(jawOpen=0.12, mouthSmile=0.28, mouthStretch=0.25, mouthUpperUp=0.1),
            "neutral": _lr(jawOpen=0.25, mouthSmile=0.35, mouthStretch=0.3, mouthUpperUp=0.15),
            "high": _lr(jawOpen=0.5, mouthSmile=0.4, mouthStretch=0.35, mouthUpperUp=0.25),
        },
        # 3 ey eh el em en er: mid vowels and syllabic consonants
        3: {
            "low": _lr(jawOpen=0.18, mouthStretch=0.2, mouthSmile=0.1),
            "neutral": _lr(jawOpen=0.35, mouthStretch=0.25, mouthSmile=0.15),
            "high": _lr(jawOpen=0.62, mouthStretch=0.3, mouthSmile=0.2, mouthLowerDown=0.2),
        },
        # 4 b p m: lips closed and pressed
        4: {"neutral": _lr(mouthClose=0.6, mouthPress=0.5, mouthRollLower=0.15)},
        # 5 r
        5: {"neutral": _lr(jawOpen=0.15, mouthFunnel=0.35, mouthPucker=0.2)},
        # 6 f v: lower lip to the upper teeth
        6: {"neutral": _lr(jawOpen=0.08, mouthRollLower=0.7, mouthUpperUp=0.3)},
        # 7 ow oy: rounded open
        7: {
            "low": _lr(jawOpen=0.2, mouthFunnel=0.5, mouthPucker=0.3),
            "neutral": _lr(jawOpen=0.35, mouthFunnel=0.6, mouthPucker=0.35),
            "high": _lr(jawOpen=0.6, mouthFunnel=0.7, mouthPucker=0.4),
        },
        # 8 th dh: tongue between the teeth
        8: {"neutral": _lr(jawOpen=0.2, tongueOut=0.55)},
        # 9 hh: open, breathy
        9: {"neutral": _lr(jawOpen=0.3, mouthLowerDown=0.1)},
        # 10 k g ng
        10: {"neutral": _lr(jawOpen=0.25, mouthStretch=0.15)},
        # 11 ch sh jh: protruded
        11: {"neutral": _lr(jawOpen=0.15, mouthFunnel=0.45, mouthPucker=0.2, mouthUpperUp=0.2)},
        # 12 n d t l
        12: {"neutral": _lr(jawOpen=0.2, mouthStretch=0.1)},
        # 13 s z zh: teeth together, spread
        13: {"neutral": _lr(jawOpen=0.08, mouthStretch=0.35, mouthSmile=0.2)},
        # 14 w uw uh: puckered
        14: {
            "low": _lr(jawOpen=0.05, mouthPucker=0.65, mouthFunnel=0.25),
            "neutral": _lr(jawOpen=0.1, mouthPucker=0.8, mouthFunnel=0.3),
            "high": _lr(jawOpen=0.25, mouthPucker=0.9, mouthFunnel=0.35),
        },
    }
    return {CATEGORY_NAMES[i]: forms for i, forms in v.items()}


def _default_dominance() -> dict[str, dict[str, float]]:
    d = {i: {"alpha": 1.0, "theta": 25.0} for i in range(15)}
    d[0] = {"alpha": 0.4, "theta": 15.0}  # silence yields to speech around it
    d[4] = {"alpha": 6.0, "theta": 40.0}  # bilabials must close
    d[6] = {"alpha": 4.0, "theta": 40.0}  # labiodentals must touch
    d[8] = {"alpha": 2.0, "theta": 40.0}
    d[9] = {"alpha": 0.3, "theta": 30.0}  # /h/ is shaped by its vowel
    for i in (10, 12):  # tongue consonants: the lips coarticulate freely
        d[i] = {"alpha": 0.6, "theta": 30.0}
    return {CATEGORY_NAMES[i]: v for i, v in d.items()}


_OCULUS = {
    SILENCE: "sil", "P": "PP", "B": "PP", "M": "PP", "F": "FF", "V": "FF", "TH": "TH",
    "DH": "TH", "T": "DD", "D": "DD", "K": "kk", "G": "kk", "NG": "kk", "CH": "CH", "JH": "CH",
    "SH": "CH", "ZH": "CH", "S": "SS", "Z": "SS", "N": "nn", "L": "nn", "R": "RR", "ER": "RR",
    "AA": "aa", "AE": "aa", "AH": "aa", "AY": "aa", "AW": "aa", "EH": "E", "EY": "E",
    "IH": "ih", "IY": "ih", "Y": "ih", "AO": "oh", "OW": "oh", "OY": "oh", "UW": "ou",
    "UH": "ou", "W": "ou", "HH": "next",
}  # fmt: skip
_RHUBARB = {
    SILENCE: "X", "P": "A", "B": "A", "M": "A", "F": "G", "V": "G", "L": "H", "AA": "D",
    "AY": "D", "AW": "D", "AE": "C", "AH": "C", "EH": "C", "EY": "C", "AO": "E", "ER": "E",
    "OY": "E", "R": "E", "OW": "F", "UW": "F", "UH": "F", "W": "F", "IH": "B", "IY": "B",
    "Y": "B", "K": "B", "G": "B", "NG": "B", "S": "B", "Z": "B", "T": "B", "D": "B", "N": "B",
    "CH": "B", "JH": "B", "SH": "B", "ZH": "B", "TH": "B", "DH": "B", "HH": "next",
}  # fmt: skip


#: The viseme profile format's name and the newest version this cgvr reads and writes.
PROFILE_FORMAT = "cgvr-viseme-profile"
PROFILE_VERSION = 1


def check_profile_version(doc: dict, errors: type[InputError] = FileFormatError) -> int:
    """The profile document's format version, checked (SECURITY.md, saved files).

    A missing ``"version"`` is version 1 (the first format; files written before the field
    was read). A newer version is refused naming what wrote it; there is no older one.
    """
    fmt = doc.get("format", PROFILE_FORMAT)
    if fmt != PROFILE_FORMAT:
        raise errors(f"'format' is {str(fmt)[:80]!r}, not {PROFILE_FORMAT!r}: not a viseme profile")
    version = doc.get("version", 1)
    problem = version_problem(
        version, current=PROFILE_VERSION, what="viseme profile", written_by=doc.get("written_by"),
        remake="write the profile again with `cgvr face profile -o`",
    )  # fmt: skip
    if problem:
        raise errors(problem)
    return version


def default_profile_dict() -> dict:
    """The built-in profile as the JSON document :func:`load_profile` reads."""
    return {
        "format": PROFILE_FORMAT,
        "version": PROFILE_VERSION,
        "written_by": writer_tag(),
        "blendshapes": list(MOUTH_SHAPES + IDLE_SHAPES),
        "visemes": _default_visemes(),
        "dominance": _default_dominance(),
        "oculus": dict(_OCULUS),
        "rhubarb": dict(_RHUBARB),
    }


@dataclass
class VisemeProfile:
    """A checked profile as arrays: ``neutral/low/high[c, b]`` weights of category ``c``.

    ``low``/``high`` equal ``neutral`` for categories without emphatic forms.
    """

    blendshapes: list[str]
    neutral: np.ndarray  # (15, B)
    low: np.ndarray  # (15, B)
    high: np.ndarray  # (15, B)
    alpha: np.ndarray  # (15,)
    theta: np.ndarray  # (15,)
    oculus: dict[str, str]
    rhubarb: dict[str, str]
    source: str = "default"
    raw: dict = field(default_factory=dict)

    def index(self, name: str) -> int:
        return self.blendshapes.index(name)

    def viseme(self, category: int, form: str = "neutral") -> dict[str, float]:
        """The non-zero weights of one viseme form, by morph name."""
        arr = {"neutral": self.neutral, "low": self.low, "high": self.high}[form][category]
        return {n: float(w) for n, w in zip(self.blendshapes, arr, strict=True) if w > 0}

    def check_morphs(self, available: list[str] | set[str]) -> None:
        """Refuse a profile naming morphs a model lacks (used by mesh exports)."""
        missing = [n for n in self.blendshapes if n not in set(available)]
        if missing:
            raise InputError(
                f"the profile names morph(s) the model lacks: {', '.join(missing)}; rename "
                "them in the profile's 'blendshapes' and 'visemes' or use a model that has them"
            )


def _weights(
    forms: dict, form: str, shapes: list[str], where: str, errors: type[InputError]
) -> np.ndarray:
    w = np.zeros(len(shapes))
    entry = forms.get(form, {})
    if not isinstance(entry, dict):
        raise errors(f"{where}.{form} must be an object of morph: weight")
    for name, value in entry.items():
        if name not in shapes:
            raise errors(
                f"{where}.{form} names morph {name!r}, which is not in 'blendshapes'; add it "
                "there or fix the name"
            )
        if not isinstance(value, int | float) or not 0.0 <= value <= 1.0:  # NaN fails too
            raise errors(f"{where}.{form}.{name} must be a number in [0, 1], got {value!r}")
        w[shapes.index(name)] = float(value)
    return w


def profile_from_dict(doc: dict, *, source: str = "<dict>") -> VisemeProfile:
    """Check a profile document and turn it into arrays; every defect is a FileFormatError."""

    class _Err(FileFormatError):
        def __init__(self, msg: str) -> None:
            super().__init__(f"{source}: {msg}")

    if not isinstance(doc, dict):
        raise _Err("a viseme profile is a JSON object")
    check_profile_version(doc, _Err)
    if "format" not in doc or "version" not in doc:  # an unversioned file is version 1: say so
        doc = {"format": PROFILE_FORMAT, "version": PROFILE_VERSION, **doc}
    base = default_profile_dict()
    shapes = doc.get("blendshapes", base["blendshapes"])
    if not isinstance(shapes, list) or not shapes or not all(isinstance(s, str) for s in shapes):
        raise _Err("'blendshapes' must be a non-empty list of morph names")
    if len(set(shapes)) != len(shapes):
        raise _Err("'blendshapes' lists a name twice")
    visemes = doc.get("visemes", base["visemes"])
    if not isinstance(visemes, dict):
        raise _Err("'visemes' must be an object keyed by category name")
    unknown = [k for k in visemes if k not in CATEGORY_NAMES]
    if unknown:
        raise _Err(
            f"'visemes' has unknown categories {unknown}; the 15 Table-1 categories are "
            + ", ".join(CATEGORY_NAMES)
        )
    n, b = len(CATEGORY_NAMES), len(shapes)
    neutral, low, high = np.zeros((n, b)), np.zeros((n, b)), np.zeros((n, b))
    for c, name in enumerate(CATEGORY_NAMES):
        forms = visemes.get(name, base["visemes"][name])
        if not isinstance(forms, dict):
            raise _Err(f"visemes.{name} must be an object with 'neutral' (and 'low'/'high')")
        where = f"visemes.{name}"
        neutral[c] = _weights(forms, "neutral", shapes, where, _Err)
        low[c] = _weights(forms, "low", shapes, where, _Err) if "low" in forms else neutral[c]
        high[c] = _weights(forms, "high", shapes, where, _Err) if "high" in forms else neutral[c]
    dom = doc.get("dominance", base["dominance"])
    alpha, theta = np.ones(n), np.full(n, 25.0)
    for c, name in enumerate(CATEGORY_NAMES):
        d = dom.get(name, base["dominance"][name]) if isinstance(dom, dict) else None
        if not isinstance(d, dict):
            raise _Err(f"dominance.{name} must be an object with 'alpha' and 'theta'")
        a, t = d.get("alpha", 1.0), d.get("theta", 25.0)
        if not all(isinstance(x, int | float) and 0 < x <= 1e6 for x in (a, t)):
            raise _Err(f"dominance.{name}: alpha and theta must be positive numbers (≤ 1e6)")
        alpha[c], theta[c] = float(a), float(t)
    maps: dict[str, dict[str, str]] = {}
    for key, allowed in (("oculus", OCULUS_VISEMES), ("rhubarb", RHUBARB_SHAPES)):
        m = dict(base[key])
        given = doc.get(key, {})
        if not isinstance(given, dict):
            raise _Err(f"'{key}' must be an object of ARPAbet phone: shape")
        for ph, shape in given.items():
            if shape not in allowed and shape != "next":
                raise _Err(f"{key}.{ph} = {shape!r}; use one of {', '.join(allowed)} or 'next'")
            m[str(ph).upper()] = shape
        maps[key] = m
    return VisemeProfile(
        list(shapes), neutral, low, high, alpha, theta, maps["oculus"], maps["rhubarb"],
        source=source, raw=doc,
    )  # fmt: skip


def default_profile() -> VisemeProfile:
    """The built-in profile (ARKit blendshape names)."""
    return profile_from_dict(default_profile_dict(), source="default")


def load_profile(path: str | os.PathLike[str] | None) -> VisemeProfile:
    """Read a profile JSON file (``None`` → the default). Missing entries take the defaults."""
    if path is None:
        return default_profile()
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such profile file; write one with `cgvr face profile -o`")
    text = read_text_limited(p, 4 * 1024 * 1024, what="viseme profile")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"{p}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc
    return profile_from_dict(doc, source=str(p))


def phone_category(phone: str) -> int:
    """Table-1 category of an ARPAbet phone (via :func:`cgvr.speech.phones.category`)."""
    return category(phone)


def known_phone(phone: str) -> bool:
    return phone in ARPABET_VOWELS or phone in ARPABET_CONSONANTS or phone == SILENCE


__all__ = [
    "CATEGORY_NAMES",
    "IDLE_SHAPES",
    "MOUTH_SHAPES",
    "OCULUS_VISEMES",
    "PROFILE_FORMAT",
    "PROFILE_VERSION",
    "RHUBARB_SHAPES",
    "VOWEL_CATEGORIES",
    "VisemeProfile",
    "check_profile_version",
    "default_profile",
    "default_profile_dict",
    "is_vowel",
    "load_profile",
    "phone_category",
    "profile_from_dict",
]
