"""Markerless AR (paper 09): SIFT tracking of a user-chosen plane, its pose, a virtual object on it.

Pipeline (paper §3, Fig. 1): the user marks the plane in a reference image → SIFT features there
→ per frame SIFT, FLANN + ratio test, MAGSAC homography (restricted to the predicted plane area
while tracking, §3) → pose from the homography and the intrinsics (IPPE) → the object rendered
with a z-buffer. Beyond the paper: between detections the plane is tracked by aligning the
reference itself to each frame (pyramidal Lucas–Kanade on locally normalized images, no
drift), One-Euro pose filter, recovery, ASIFT fallback for steep views, several planes at once.
With a registered 3-D model of a solid (descriptors on 3-D points, and its mesh),
:class:`ModelTracker` takes the pose from every visible face (guided matching, PnP + RANSAC,
LM) and refines it on the mesh's edges (:mod:`cgvr.ar.model`).
"""

from cgvr.ar.align import Alignment, Template, align, local_normalize, make_template
from cgvr.ar.features import (
    Detection,
    DetectorConfig,
    Reference,
    TooFewFeaturesError,
    apply_homography,
    build_reference,
    corner_error,
    find_plane,
)
from cgvr.ar.model import (
    Model3D,
    ModelTracker,
    ModelTrackerConfig,
    draw_model,
    load_model,
    refine_pose,
    register_model,
    save_model,
)
from cgvr.ar.pipeline import POSE_COLUMNS, PlaneTarget, poses_csv, track_frames
from cgvr.ar.pose import (
    Intrinsics,
    Pose,
    PoseFilter,
    calibrate_from_frames,
    pose_from_homography,
    project,
)
from cgvr.ar.render import ArObject, axes, cube, load_object, make_object, render_object
from cgvr.ar.synth import poster, synthetic_sequence, tilted_view, write_sample
from cgvr.ar.tracker import Tracker, TrackerConfig, TrackResult

__all__ = [
    "POSE_COLUMNS",
    "Alignment",
    "ArObject",
    "Detection",
    "DetectorConfig",
    "Intrinsics",
    "Model3D",
    "ModelTracker",
    "ModelTrackerConfig",
    "PlaneTarget",
    "Pose",
    "PoseFilter",
    "Reference",
    "Template",
    "TooFewFeaturesError",
    "TrackResult",
    "Tracker",
    "TrackerConfig",
    "align",
    "apply_homography",
    "axes",
    "build_reference",
    "calibrate_from_frames",
    "corner_error",
    "cube",
    "draw_model",
    "find_plane",
    "load_model",
    "load_object",
    "local_normalize",
    "make_object",
    "make_template",
    "pose_from_homography",
    "poses_csv",
    "poster",
    "project",
    "refine_pose",
    "register_model",
    "render_object",
    "save_model",
    "synthetic_sequence",
    "tilted_view",
    "track_frames",
    "write_sample",
]
