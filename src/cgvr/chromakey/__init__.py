"""Digital-art chroma key (paper 10): the visitor inside the painting, at real size, live.

A camera films the visitor in front of a green sheet; the keyer (:mod:`.keyer`) pulls a soft
matte with spill suppression; :mod:`.realsize` scales the visitor by the artwork's reference
object (Henry VIII 190 cm; the Great Wave's boat 0.9 m deep) and stands them on its anchor;
:mod:`.pipeline` runs it per frame, for video files and for the studio's live kiosk.
"""

from __future__ import annotations

from cgvr.chromakey.catalogue import Artwork, Reference, list_artworks, load_artwork, save_artwork
from cgvr.chromakey.keyer import (
    Keyer,
    KeyResult,
    KeySettings,
    NoKeyColorWarning,
    estimate_key_color,
    estimate_plate,
    guided_refine,
    hard_band_share,
    key_frame,
    luma_difference,
    matte,
    sharpen_hard_edges,
    warm_up,
)
from cgvr.chromakey.pipeline import (
    KioskFrame,
    composite_into_artwork,
    composite_video,
    run_stages,
    write_video,
)
from cgvr.chromakey.realsize import (
    CameraCalibration,
    Extent,
    MeasuredHeight,
    Placement,
    check_height,
    measure_from_matte,
    measure_height,
    paper_ratio,
    place_visitor,
    project_person,
    resolve_height,
    target_pixels,
    visitor_extent,
)
from cgvr.chromakey.synth import draw_visitor, green_screen, green_screen_sample

__all__ = [
    "Artwork",
    "CameraCalibration",
    "Extent",
    "KeyResult",
    "KeySettings",
    "Keyer",
    "KioskFrame",
    "MeasuredHeight",
    "NoKeyColorWarning",
    "Placement",
    "Reference",
    "check_height",
    "composite_into_artwork",
    "composite_video",
    "draw_visitor",
    "estimate_key_color",
    "estimate_plate",
    "green_screen",
    "green_screen_sample",
    "guided_refine",
    "hard_band_share",
    "key_frame",
    "list_artworks",
    "load_artwork",
    "luma_difference",
    "matte",
    "measure_from_matte",
    "measure_height",
    "paper_ratio",
    "place_visitor",
    "project_person",
    "resolve_height",
    "run_stages",
    "save_artwork",
    "sharpen_hard_edges",
    "target_pixels",
    "visitor_extent",
    "warm_up",
    "write_video",
]
