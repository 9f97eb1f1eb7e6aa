"""Facial-expression recognition by adaptive templates (paper 08, Attipoe & Yan).

Feature points on brows, eyes and mouth (+ chin and contour) → similarity-normalized 256×256
frame → one template a class (the mean of its training faces) → the seven summed point distances,
nearest wins; templates adapted to one person from a few labelled frames.

* :func:`detect_landmarks` — MediaPipe face mesh (offline, in the wheel) → canonical 68 points;
* :func:`normalize_points`, :func:`train_templates`, :func:`classify`, :func:`adapt_templates`;
* :class:`Recognizer` — images/video frames → :class:`FaceResult` per face;
* :func:`learn_point_weights`, :func:`train_linear` — the better classifiers on the same points;
* :mod:`~cgvr.expression.synth` / :func:`generate_set` — the rendered seven-class training set.
"""

from cgvr.expression.annotations import read_annotation, read_pts, read_tem
from cgvr.expression.classifiers import (
    FEATURES,
    LinearModel,
    geometric_features,
    load_linear,
    train_linear,
)
from cgvr.expression.dataset import (
    Sample,
    by_identity_split,
    generate_set,
    london_set,
    read_set,
    sample_dir,
)
from cgvr.expression.detect import (
    NoFaceError,
    detect_landmarks,
    image_from_bytes,
    load_image,
    normalize_intensity,
)
from cgvr.expression.evaluate import Evaluation, evaluate, evaluate_adaptive, plot_evaluation
from cgvr.expression.method import (
    CLASSES,
    Classification,
    Templates,
    adapt_templates,
    classify,
    classify_many,
    learn_point_weights,
    load_templates,
    margin_confidence,
    normalize_points,
    templates_from_dict,
    train_templates,
    with_weights,
)
from cgvr.expression.points import (
    GROUPS,
    LONDON189_TO_68,
    MEDIAPIPE_TO_68,
    POINT_SETS,
    Landmarks,
    interocular,
    to_canonical,
)
from cgvr.expression.recognize import (
    METHODS,
    FaceResult,
    Recognizer,
    Smoother,
    default_linear,
    default_templates,
    draw_faces,
    process_frames,
)
from cgvr.expression.synth import RECIPES, RECIPES_DOC

__all__ = [
    "CLASSES",
    "FEATURES",
    "GROUPS",
    "LONDON189_TO_68",
    "MEDIAPIPE_TO_68",
    "METHODS",
    "POINT_SETS",
    "RECIPES",
    "RECIPES_DOC",
    "Classification",
    "Evaluation",
    "FaceResult",
    "Landmarks",
    "LinearModel",
    "NoFaceError",
    "Recognizer",
    "Sample",
    "Smoother",
    "Templates",
    "adapt_templates",
    "by_identity_split",
    "classify",
    "classify_many",
    "default_linear",
    "default_templates",
    "detect_landmarks",
    "draw_faces",
    "evaluate",
    "evaluate_adaptive",
    "generate_set",
    "geometric_features",
    "image_from_bytes",
    "interocular",
    "learn_point_weights",
    "load_image",
    "load_linear",
    "load_templates",
    "london_set",
    "margin_confidence",
    "normalize_intensity",
    "normalize_points",
    "plot_evaluation",
    "process_frames",
    "read_annotation",
    "read_pts",
    "read_set",
    "read_tem",
    "sample_dir",
    "templates_from_dict",
    "to_canonical",
    "train_linear",
    "train_templates",
    "with_weights",
]
