"""Generated labelled faces: the ICT-FaceKit head with FACS blendshape recipes, drawn on the CPU.

No public set with the seven classes is in reach, so the training and test faces are rendered:
ICT-FaceKit's neutral head and its 53 ARKit-named expression shapes (``ICT-FaceKit/README.md``
maps them to FACS action units), mixed by one :data:`RECIPES` entry a class, on a new identity,
intensity, head pose, light and camera each time. The landmark ground truth is the projection
of ICT's 68 Multi-PIE landmark vertices, which follow the mesh through every shape.

Identity: the ICT identity PCA is not among the staged files, so identities are smooth,
seeded deformations of the neutral head (:func:`random_identity`): overall width/height/depth,
and Gaussian displacement fields around the eyes, brows, nose, mouth, cheeks and jaw (eye
spacing and size, brow height, nose length and width, mouth width and lip height, jaw width,
chin length), plus skin, lip, brow and iris colours.
"""

from __future__ import annotations

import json
import os
import tarfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cgvr.core.errors import InputError
from cgvr.core.mesh import compute_vertex_normals
from cgvr.core.raster import rasterize
from cgvr.expression.method import CLASSES

#: FACS recipes: action units → ICT/ARKit shapes at full intensity (×0.55–1 a face, ±15 % an AU).
#:
#: Each class follows an EMFACS prototype of Ekman, Friesen & Hager's FACS Investigator's Guide
#: (2002); shapes name their AU by ICT-FaceKit's README table ("closest relation to FACS units"):
#: browInnerUp AU1, browOuterUp AU2, browDown AU4, eyeWide AU5, cheekSquint AU6, eyeSquint AU7,
#: noseSneer AU9, mouthShrugUpper AU10, mouthUpperUp AU11, mouthSmile AU12, mouthFrown AU15,
#: mouthLowerDown AU16 (with AU25 lips part), mouthShrugLower AU17, mouthStretch AU20,
#: mouthPress AU24, mouthRollUpper AU28 (lips drawn in: the tight lips of AU23), jawOpen AU26
#: at low weight (AU27 at full), eyeBlink AU45.
#:
#: * happiness 6+12 (+25): corners out ≈ 9 and up ≈ 11 % of the inter-ocular distance (IOD)
#:   on the ground truth at the mean intensity — more than the London set's real smiles (out 7.9,
#:   up 5.5 % IOD on the detector's points), so the smile is not too weak;
#: * sadness 1+4+15 (+17);
#: * surprise 1+2+5B+26/27: brows up, lids wide, jaw dropped;
#: * fear 1+2+4+5+7+20+25: the brows raised *and* drawn together (1+2 with 4), the lids wide
#:   (5, lower lid tense: 7), the lips stretched sideways (20) and parted (25). It had a jaw
#:   drop (jawOpen 0.2 + mouthLowerDown 0.4: lower lip down 12 %, corners down 9 % IOD) which
#:   made fear a small surprise and pulled the corners down, against AU20's sideways pull; the
#:   guide's fear prototypes take 25, 26 or 27, and 25 keeps fear apart from surprise's 26/27;
#: * anger 4+5+7+23/24;
#: * disgust 9+10 (+11+15+16+17, with 4 and 6 as the guide's variants);
#: * neutral: no AU (plus the small random activity every face gets).
RECIPES: dict[str, dict[str, object]] = {
    "happiness": {
        "aus": "AU6 cheek raiser + AU12 lip corner puller (+ AU11, AU25 lips part)",
        "shapes": {"cheekSquint": 0.8, "mouthSmile": 1.0, "eyeSquint": 0.25, "jawOpen": 0.08,
                   "mouthUpperUp": 0.2},
    },
    "sadness": {
        "aus": "AU1 inner brow raiser + AU4 brow lowerer + AU15 lip corner depressor"
        " + AU17 chin raiser",
        "shapes": {"browInnerUp": 1.0, "browDown": 0.35, "mouthFrown": 1.0, "mouthShrugLower": 0.6,
                   "eyeBlink": 0.2},
    },
    "surprise": {
        "aus": "AU1 + AU2 brow raisers + AU5 upper lid raiser + AU26/27 jaw drop",
        "shapes": {"browInnerUp": 1.0, "browOuterUp": 1.0, "eyeWide": 1.0, "jawOpen": 0.55},
    },
    "fear": {
        "aus": "AU1 + AU2 + AU4 brows + AU5 lid raiser + AU7 lid tightener"
        " + AU20 lip stretcher + AU25 lips part",
        "shapes": {"browInnerUp": 1.0, "browOuterUp": 0.6, "browDown": 0.45, "eyeWide": 1.0,
                   "eyeSquint": 0.2, "mouthStretch": 1.0, "mouthLowerDown": 0.35,
                   "jawOpen": 0.05},
    },
    "anger": {
        "aus": "AU4 brow lowerer + AU5 upper lid raiser + AU7 lid tightener"
        " + AU23/24 lip tightener/pressor",
        "shapes": {"browDown": 1.0, "eyeSquint": 0.6, "eyeWide": 0.2, "mouthPress": 0.9,
                   "mouthRollUpper": 0.2, "mouthShrugLower": 0.3, "noseSneer": 0.2},
    },
    "disgust": {
        "aus": "AU9 nose wrinkler + AU10 upper lip raiser + AU11 + AU15 + AU16 + AU17 (+ AU4, AU6)",
        "shapes": {"noseSneer": 1.0, "mouthShrugUpper": 0.8, "mouthUpperUp": 0.7,
                   "mouthFrown": 0.4, "mouthLowerDown": 0.3, "mouthShrugLower": 0.4,
                   "browDown": 0.4, "cheekSquint": 0.4, "eyeSquint": 0.3},
    },
    "neutral": {"aus": "none (AU0)", "shapes": {}},
}  # fmt: skip

#: the recipes as text, for the studio page and the README
RECIPES_DOC: dict[str, str] = {c: str(r["aus"]) for c, r in RECIPES.items()}

ICT_DIR = "characters/ict-facekit"
_BROW_DROP = 0.8  # cm the brows are lowered (see random_identity)
_BROW_OFFSET = 0.12  # cm above ICT's brow landmark vertices: the painted brow band's centre

# vertex ranges of the ICT head (ICT-FaceKit README, "Face Model Topology")
_FACE = (0, 9409)
_HEAD = (9409, 11248)
_MOUTH = (11248, 13294)
_SOCKETS = (13294, 14062)
_GUMS = (14062, 17039)
_TEETH = (17039, 21451)
_SCLERA = ((21451, 22221), (23021, 23791))
_IRIS = ((22221, 23021), (23791, 24591))
_HIDDEN = (24591, 25351)  # lacrimal fluid, eye blend and occlusion shells (transparent)
_LASHES = (25351, 26719)


@dataclass
class FaceModel:
    """The ICT head: neutral vertices (cm), triangles, expression deltas, landmark vertices."""

    neutral: np.ndarray  # (V, 3) float32
    tris: np.ndarray  # (T, 3) int32
    shapes: dict[str, np.ndarray]  # name → (V, 3) float32 delta from neutral
    landmarks: np.ndarray  # (68,) vertex ids, Multi-PIE order
    region: np.ndarray  # (V,) uint8 part id (see _paint)


def _parse_obj_vertices(text: str) -> np.ndarray:
    lines = [ln[2:] for ln in text.splitlines() if ln.startswith("v ")]
    return np.array(" ".join(lines).split(), dtype=np.float32).reshape(-1, 3)


def _parse_obj_faces(text: str) -> np.ndarray:
    tris: list[tuple[int, int, int]] = []
    for ln in text.splitlines():
        if ln.startswith("f "):
            ids = [int(tok.split("/")[0]) - 1 for tok in ln.split()[1:]]
            tris.extend((ids[0], ids[k], ids[k + 1]) for k in range(1, len(ids) - 1))
    return np.asarray(tris, dtype=np.int32)


def _cache_dir() -> Path:
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "cgvr" / "expression"


def load_face_model(data_root: str | Path) -> FaceModel:
    """Read the staged ICT-FaceKit files (``<data_root>/characters/ict-facekit``); the 53 shapes
    come from the .tar.xz (decoded once, then cached as .npz under ~/.cache/cgvr/expression)."""
    root = Path(data_root) / ICT_DIR
    neutral_path = root / "FaceXModel" / "generic_neutral_mesh.obj"
    tar_path = root / "FaceXModel_expressions_all.tar.xz"
    if not neutral_path.is_file() or not tar_path.is_file():
        raise InputError(f"ICT-FaceKit not found under {root}: pass the shared data folder")
    text = neutral_path.read_text()
    neutral = _parse_obj_vertices(text)
    tris = _parse_obj_faces(text)
    meta = json.loads((root / "FaceXModel" / "vertex_indices.json").read_text())
    landmarks = np.asarray(meta["idx_to_landmark_verts"], dtype=np.int64)
    cache = _cache_dir() / f"ict_shapes_{tar_path.stat().st_size}.npz"
    if cache.is_file():
        with np.load(cache) as z:
            shapes = {k: z[k] for k in z.files}
    else:
        shapes = {}
        with tarfile.open(tar_path, "r:xz") as tar:
            for member in tar:
                name = Path(member.name).stem
                if (
                    not member.isfile()
                    or not member.name.endswith(".obj")
                    or name == "generic_neutral_mesh"
                ):
                    continue
                fh = tar.extractfile(member)
                assert fh is not None
                v = _parse_obj_vertices(fh.read().decode())
                shapes[name] = (v - neutral).astype(np.float32)
        cache.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, **shapes)
        tmp.replace(cache)
    keep = ~((tris >= _HIDDEN[0]) & (tris < _HIDDEN[1])).any(axis=1)
    region = np.zeros(len(neutral), dtype=np.uint8)
    for rid, (a, b) in enumerate([_FACE, _HEAD, _MOUTH, _SOCKETS, _GUMS, _TEETH, _LASHES]):
        region[a:b] = rid
    for a, b in _SCLERA:
        region[a:b] = 7
    for a, b in _IRIS:
        region[a:b] = 8
    return FaceModel(neutral, tris[keep], shapes, landmarks, region)


# ---------------------------------------------------------------- identity and appearance


@dataclass
class Identity:
    """One generated person: a displacement of the neutral head and colours."""

    seed: int
    offset: np.ndarray  # (V, 3) cm
    skin: np.ndarray  # RGB 0..1
    lips: np.ndarray
    brows: np.ndarray
    iris: np.ndarray


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def random_identity(model: FaceModel, seed: int, *, spread: float = 0.6) -> Identity:
    """A seeded person: smooth shape changes around the facial features + colours.

    ``spread`` scales every shape change (1 = the full ranges below; the default 0.6 keeps the
    faces within a plausible adult range)."""
    rng = np.random.default_rng(seed)
    v = model.neutral.astype(np.float64)
    lm = v[model.landmarks]
    centre = lm[27:36].mean(axis=0)
    off = np.zeros_like(v)
    rel = v - centre
    off += rel * (rng.normal(0, [0.05, 0.04, 0.05]))  # global proportions
    features = {  # anchor (landmark ids) → (sigma cm, displacement std cm per axis)
        "eye_l": (list(range(36, 42)), 1.3, [0.25, 0.12, 0.08]),
        "eye_r": (list(range(42, 48)), 1.3, [0.25, 0.12, 0.08]),
        "brows": (list(range(17, 27)), 2.2, [0.05, 0.25, 0.1]),
        "nose": (list(range(27, 36)), 1.6, [0.1, 0.25, 0.25]),
        "mouth": (list(range(48, 68)), 1.5, [0.1, 0.2, 0.15]),
        "chin": ([7, 8, 9], 2.5, [0.1, 0.35, 0.2]),
        "jaw_l": ([2, 3, 4], 2.5, [0.4, 0.1, 0.1]),
        "jaw_r": ([12, 13, 14], 2.5, [0.4, 0.1, 0.1]),
    }
    sym = rng.normal(0, 1, 3)
    for name, (ids, sigma, std) in features.items():
        a = lm[ids].mean(axis=0)
        d = rng.normal(0, 1, 3) * np.asarray(std)
        if name in ("eye_l", "jaw_l"):
            d = sym * np.asarray(std)
        if name in ("eye_r", "jaw_r"):
            d = sym * np.asarray(std) * np.array([-1.0, 1.0, 1.0])  # mirror: spacing / width
        g = np.exp(-np.sum((v - a) ** 2, axis=1) / (2 * sigma**2))
        off += g[:, None] * d
    # the ICT head's brows sit higher over the eyes than the London photos' (by ~6 % of the
    # inter-ocular distance in the normalized frame): lower them for every identity
    for k in range(17, 27):
        g = np.exp(-np.sum((v - lm[k]) ** 2, axis=1) / (2 * 0.8**2))
        off[:, 1] -= g * _BROW_DROP / spread
    # rigid parts of the eyes move as a whole with the nearest eye anchor
    for (a0, b0), (a1, b1), eye in zip(_SCLERA, _IRIS, ((36, 42), (42, 48)), strict=True):
        sel = np.r_[a0:b0, a1:b1]
        off[sel] = off[model.landmarks[list(range(*eye))]].mean(axis=0)
    off *= spread
    tones = np.array([[0.95, 0.78, 0.66], [0.87, 0.67, 0.52], [0.72, 0.52, 0.38],
                      [0.55, 0.38, 0.26], [0.40, 0.27, 0.18], [0.93, 0.74, 0.60]])  # fmt: skip
    skin = tones[rng.integers(len(tones))] * rng.uniform(0.92, 1.05, 3)
    lips = skin * np.array([0.85, 0.55, 0.55]) * rng.uniform(0.85, 1.0)
    brows = np.array([0.16, 0.11, 0.07]) * rng.uniform(0.5, 1.6)
    iris = [np.array([0.30, 0.18, 0.08]), np.array([0.2, 0.35, 0.5]), np.array([0.15, 0.1, 0.05])]
    return Identity(seed, off.astype(np.float32), np.clip(skin, 0, 1), np.clip(lips, 0, 1),
                    np.clip(brows, 0, 1), iris[rng.integers(3)])  # fmt: skip


def _paint(model: FaceModel, ident: Identity) -> np.ndarray:
    """Per-vertex albedo: skin, brows (near ICT's brow landmarks), lips (inside the outer lip
    contour), sclera, iris, teeth, mouth interior, lashes."""
    v = model.neutral.astype(np.float64)
    lm = v[model.landmarks]
    col = np.tile(ident.skin, (len(v), 1))
    face = model.region == 0
    # brows: a band above the brow landmark polyline, thicker at the inner end
    dist = np.full(len(v), np.inf)
    for a, b in [(17, 22), (22, 27)]:
        pts = lm[a:b] + np.array([0.0, _BROW_OFFSET, 0.0])
        for k in range(len(pts) - 1):
            dist = np.minimum(dist, _segment_distance(v, pts[k], pts[k + 1]))
    brow = face & (dist < 0.42)
    wgt = np.clip((0.42 - dist) / 0.15, 0, 1)[:, None]
    col = np.where(brow[:, None], col * (1 - wgt) + ident.brows * wgt, col)
    # lips: inside the outer lip polygon in the frontal (x, y) view
    from matplotlib.path import Path as MplPath

    outer = MplPath(lm[48:60, :2])
    inside = face & outer.contains_points(v[:, :2]) & (v[:, 2] > lm[48:60, 2].min() - 1.0)
    col[inside] = ident.lips
    region = model.region
    col[region == 2] = [0.35, 0.12, 0.12]  # mouth socket
    col[region == 3] = [0.55, 0.3, 0.3]  # eye sockets
    col[region == 4] = [0.75, 0.4, 0.42]  # gums and tongue
    col[region == 5] = [0.92, 0.9, 0.84]  # teeth
    col[region == 6] = ident.brows * 0.6  # lashes
    col[region == 7] = [0.93, 0.92, 0.9]
    col[region == 8] = ident.iris
    # pupils: the innermost iris vertices (largest z) darker
    for a, b in _IRIS:
        z = v[a:b, 2]
        col[a:b][z > np.quantile(z, 0.75)] = [0.03, 0.03, 0.03]
    return col


# ---------------------------------------------------------------- scenes


@dataclass
class Scene:
    """Everything random about one picture besides the identity and the class."""

    intensity: float
    jitter: dict[str, float]
    yaw: float
    pitch: float
    roll: float
    light: np.ndarray  # unit direction towards the key light (camera space)
    ambient: float
    focal: float  # focal length in image heights
    shift: np.ndarray  # face centre offset in image fractions
    scale: float  # face size as a fraction of the image height
    background: tuple[np.ndarray, np.ndarray]


def random_scene(rng: np.random.Generator, *, max_pose: float = 8.0) -> Scene:
    """Intensity 0.55–1, ±max_pose° yaw/pitch, ±8° roll, a key light from the front half-space,
    focal length 1.2–3 image heights, face filling 35–55 % of the picture."""
    light = np.array([rng.uniform(-0.7, 0.7), rng.uniform(-0.2, 0.8), 1.0])
    return Scene(
        intensity=float(rng.uniform(0.55, 1.0)),
        jitter={},
        yaw=float(rng.uniform(-max_pose, max_pose)),
        pitch=float(rng.uniform(-max_pose * 0.7, max_pose * 0.7)),
        roll=float(rng.uniform(-8, 8)),
        light=light / np.linalg.norm(light),
        ambient=float(rng.uniform(0.25, 0.45)),
        focal=float(rng.uniform(1.2, 3.0)),
        shift=rng.uniform(-0.06, 0.06, 2),
        scale=float(rng.uniform(0.4, 0.6)),
        background=(rng.uniform(0.1, 0.9, 3), rng.uniform(0.1, 0.9, 3)),
    )


def expression_weights(label: str, intensity: float, rng: np.random.Generator) -> dict[str, float]:
    """ICT shape weights for one class: the recipe × intensity, each AU ±15 %, slight left/right
    asymmetry, and small random activity of the other shapes (nobody is perfectly still)."""
    recipe = RECIPES[label]["shapes"]
    assert isinstance(recipe, dict)
    out: dict[str, float] = {}
    for base, w in recipe.items():
        k = float(w) * intensity * rng.uniform(0.85, 1.15)
        for side in ("_L", "_R"):
            out[base + side] = k * rng.uniform(0.9, 1.1)
        out[base] = k
    for name in ("eyeBlink", "browInnerUp", "mouthSmile", "jawOpen", "eyeLookDown", "eyeLookUp"):
        for side in ("", "_L", "_R"):
            out[name + side] = out.get(name + side, 0.0) + abs(rng.normal(0, 0.04))
    return out


def _rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    y, p, r = np.radians([yaw, pitch, roll])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    return rz @ rx @ ry


@dataclass
class RenderedFace:
    image: np.ndarray  # (H, W, 3) uint8 RGB
    landmarks68: np.ndarray  # (68, 2) pixels, canonical (image-left first) order
    label: str
    weights: dict[str, float]


def render_face(
    model: FaceModel,
    ident: Identity,
    label: str,
    scene: Scene,
    *,
    size: int = 320,
    rng: np.random.Generator | None = None,
) -> RenderedFace:
    """Draw one labelled face and project its 68 landmark vertices (the ground truth)."""
    rng = rng or np.random.default_rng(0)
    weights = expression_weights(label, scene.intensity, rng)
    v = model.neutral.astype(np.float64) + ident.offset
    for name, w in weights.items():
        d = model.shapes.get(name)
        if d is not None and w > 0:
            v = v + w * d
    lm3 = v[model.landmarks]
    centre = lm3[27:36].mean(axis=0) * np.array([1, 0.5, 1]) + lm3[8] * np.array([0, 0.5, 0])
    rot = _rotation(scene.yaw, scene.pitch, scene.roll)
    cam = (v - centre) @ rot.T
    face_h = float(np.ptp(lm3[:, 1])) * 1.35  # brow-to-chin × margin, cm
    dist = scene.focal * face_h / scene.scale  # camera distance so the face fills `scale`
    z = dist - cam[:, 2]
    f = scene.focal * size
    x = f * cam[:, 0] / z + size * (0.5 + scene.shift[0])
    y = -f * cam[:, 1] / z + size * (0.5 + scene.shift[1])
    normals = compute_vertex_normals(cam, model.tris)
    albedo = _paint(model, ident)
    view = np.stack([-cam[:, 0], -cam[:, 1], z], axis=1)
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    ndl = np.clip(normals @ scene.light, 0.0, 1.0)
    fill = np.clip(normals @ np.array([-scene.light[0], 0.2, 0.8]) / 1.0, 0, 1) * 0.2
    half = scene.light + view
    half /= np.linalg.norm(half, axis=1, keepdims=True)
    spec = np.clip(np.sum(normals * half, axis=1), 0, 1) ** 24 * 0.18
    spec[model.region >= 7] *= 3.0  # wet eyes
    shade = scene.ambient + (1.0 - scene.ambient) * ndl + fill
    colour = albedo * shade[:, None] + spec[:, None]
    yy = np.linspace(0, 1, size)[:, None, None]
    bg = scene.background[0] * (1 - yy) + scene.background[1] * yy
    bg = np.broadcast_to(bg, (size, size, 3)) + rng.normal(0, 0.015, (size, size, 3))
    img = rasterize(np.stack([x, y], axis=1), z, colour, model.tris, bg)
    lm2 = np.stack([x, y], axis=1)[model.landmarks]
    return RenderedFace(img, lm2, label, weights)


def check_class(label: str) -> str:
    if label not in CLASSES:
        raise InputError(f"unknown expression {label!r}")
    return label
