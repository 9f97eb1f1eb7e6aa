"""BodySpeech gestures (paper 01 §3.2.1, §3.3.2): the gesture motion graph and speech-driven
gesture synthesis.

* database — :func:`load_database` (BVH + annotation file, or automatic annotation),
  :func:`annotate_motion`, :func:`default_databases` (the embedded synthetic library);
* graph — :func:`build_motion_graph`, :func:`graph_report`, :func:`plot_graph`, profiles
  (:func:`save_profile`/:func:`load_profile`), :func:`default_graph`;
* synthesis — :func:`synthesize_gestures` (a :class:`cgvr.speech.SpeechAnalysis`) or
  :func:`synthesize_from_accents` → :class:`GestureAnimation` (motion + timeline).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cgvr.core.lazy import lazy_exports

if TYPE_CHECKING:  # the names, for type checkers; at run time they load on first use
    from cgvr.gesture.annotate import (
        AnnotateParams,
        annotate_motion,
        load_database,
        make_database,
        read_annotation,
        write_annotation,
    )
    from cgvr.gesture.generate import default_databases, generate_database
    from cgvr.gesture.graph import (
        GraphEdge,
        GraphParams,
        MotionGraph,
        build_motion_graph,
        default_graph,
        default_joint_weights,
        graph_report,
        load_profile,
        plot_graph,
        save_profile,
    )
    from cgvr.gesture.synth import (
        GestureAnimation,
        PlacedGesture,
        SynthesisParams,
        synthesize_from_accents,
        synthesize_gestures,
    )
    from cgvr.gesture.types import PHASES, GesturalPhrase, GestureDatabase, Phase

# Lazy (PEP 562): `import cgvr.gesture` costs nothing until a name is used, so the CLI
# loads only what the command runs.
_WHERE = {
    "AnnotateParams": "cgvr.gesture.annotate",
    "GesturalPhrase": "cgvr.gesture.types",
    "GestureAnimation": "cgvr.gesture.synth",
    "GestureDatabase": "cgvr.gesture.types",
    "GraphEdge": "cgvr.gesture.graph",
    "GraphParams": "cgvr.gesture.graph",
    "MotionGraph": "cgvr.gesture.graph",
    "PHASES": "cgvr.gesture.types",
    "Phase": "cgvr.gesture.types",
    "PlacedGesture": "cgvr.gesture.synth",
    "SynthesisParams": "cgvr.gesture.synth",
    "annotate_motion": "cgvr.gesture.annotate",
    "build_motion_graph": "cgvr.gesture.graph",
    "default_databases": "cgvr.gesture.generate",
    "default_graph": "cgvr.gesture.graph",
    "default_joint_weights": "cgvr.gesture.graph",
    "generate_database": "cgvr.gesture.generate",
    "graph_report": "cgvr.gesture.graph",
    "load_database": "cgvr.gesture.annotate",
    "load_profile": "cgvr.gesture.graph",
    "make_database": "cgvr.gesture.annotate",
    "plot_graph": "cgvr.gesture.graph",
    "read_annotation": "cgvr.gesture.annotate",
    "save_profile": "cgvr.gesture.graph",
    "synthesize_from_accents": "cgvr.gesture.synth",
    "synthesize_gestures": "cgvr.gesture.synth",
    "write_annotation": "cgvr.gesture.annotate",
}


__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())


__all__ = [
    "PHASES",
    "AnnotateParams",
    "GesturalPhrase",
    "GestureAnimation",
    "GestureDatabase",
    "GraphEdge",
    "GraphParams",
    "MotionGraph",
    "Phase",
    "PlacedGesture",
    "SynthesisParams",
    "annotate_motion",
    "build_motion_graph",
    "default_databases",
    "default_graph",
    "default_joint_weights",
    "generate_database",
    "graph_report",
    "load_database",
    "load_profile",
    "make_database",
    "plot_graph",
    "read_annotation",
    "save_profile",
    "synthesize_from_accents",
    "synthesize_gestures",
    "write_annotation",
]
