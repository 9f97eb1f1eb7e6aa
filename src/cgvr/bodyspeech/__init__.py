"""BodySpeech, whole (paper 01 §3.1, §4): speech → gestures + emphatic face on one avatar.

Joins :mod:`cgvr.speech` (pitch accents, phones), :mod:`cgvr.gesture` (gesture motion graph,
§3.2.1/§3.3.2) and :mod:`cgvr.face` (visemes, §3.2.2/§3.3.3) into the paper's system:

* :func:`generate` — one recording (and its text) → :class:`BodySpeechResult`: one Motion on
  the default avatar (body from the gestures, the idle head on top), morph weights, timeline,
  per-stage timings; :class:`BodySpeechParams` — the synthesis screen's sliders (Fig. 9);
* :func:`write_bodyspeech_glb` — body and face in ONE glTF clip; BVH, face CSV, timeline JSON,
  the Fig. 5-style picture with the selected gestures;
* :class:`BodySpeechProfile` — the animator's saved profile (gesture graph + visemes), a
  versioned file written atomically (:func:`save_bodyspeech_profile`,
  :func:`read_bodyspeech_profile`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cgvr.core.lazy import lazy_exports

if TYPE_CHECKING:  # the names, for type checkers; at run time they load on first use
    from cgvr.bodyspeech.export import (
        CLIP,
        render_timeline_png,
        write_audio_beside,
        write_bodyspeech_bvh,
        write_bodyspeech_glb,
        write_face_csv,
        write_timeline,
        write_timeline_png,
    )
    from cgvr.bodyspeech.pipeline import (
        BodySpeechParams,
        BodySpeechResult,
        check_transcript,
        combine,
        generate,
        retarget,
        sample_motion,
    )
    from cgvr.bodyspeech.profile import (
        PROFILE_VERSION,
        SUFFIX,
        BodySpeechProfile,
        default_bodyspeech_profile,
        list_profile_files,
        make_profile,
        parse_bodyspeech_profile,
        profile_bytes,
        read_bodyspeech_profile,
        save_bodyspeech_profile,
        sweep_stale_parts,
    )

# Lazy (PEP 562): `import cgvr.bodyspeech` costs nothing until a name is used, so the
# CLI loads only what the command runs.
_WHERE = {
    "BodySpeechParams": "cgvr.bodyspeech.pipeline",
    "BodySpeechProfile": "cgvr.bodyspeech.profile",
    "BodySpeechResult": "cgvr.bodyspeech.pipeline",
    "CLIP": "cgvr.bodyspeech.export",
    "PROFILE_VERSION": "cgvr.bodyspeech.profile",
    "SUFFIX": "cgvr.bodyspeech.profile",
    "check_transcript": "cgvr.bodyspeech.pipeline",
    "combine": "cgvr.bodyspeech.pipeline",
    "default_bodyspeech_profile": "cgvr.bodyspeech.profile",
    "generate": "cgvr.bodyspeech.pipeline",
    "list_profile_files": "cgvr.bodyspeech.profile",
    "make_profile": "cgvr.bodyspeech.profile",
    "parse_bodyspeech_profile": "cgvr.bodyspeech.profile",
    "profile_bytes": "cgvr.bodyspeech.profile",
    "read_bodyspeech_profile": "cgvr.bodyspeech.profile",
    "render_timeline_png": "cgvr.bodyspeech.export",
    "retarget": "cgvr.bodyspeech.pipeline",
    "sample_motion": "cgvr.bodyspeech.pipeline",
    "save_bodyspeech_profile": "cgvr.bodyspeech.profile",
    "sweep_stale_parts": "cgvr.bodyspeech.profile",
    "write_audio_beside": "cgvr.bodyspeech.export",
    "write_bodyspeech_bvh": "cgvr.bodyspeech.export",
    "write_bodyspeech_glb": "cgvr.bodyspeech.export",
    "write_face_csv": "cgvr.bodyspeech.export",
    "write_timeline": "cgvr.bodyspeech.export",
    "write_timeline_png": "cgvr.bodyspeech.export",
}


__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())


__all__ = [
    "CLIP",
    "PROFILE_VERSION",
    "SUFFIX",
    "BodySpeechParams",
    "BodySpeechProfile",
    "BodySpeechResult",
    "check_transcript",
    "combine",
    "default_bodyspeech_profile",
    "generate",
    "list_profile_files",
    "make_profile",
    "parse_bodyspeech_profile",
    "profile_bytes",
    "read_bodyspeech_profile",
    "render_timeline_png",
    "retarget",
    "sample_motion",
    "save_bodyspeech_profile",
    "sweep_stale_parts",
    "write_audio_beside",
    "write_bodyspeech_bvh",
    "write_bodyspeech_glb",
    "write_face_csv",
    "write_timeline",
    "write_timeline_png",
]
