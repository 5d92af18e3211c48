"""The simulated patient's face: ARKit blendshapes on a MuJoCo mesh, gaze/head pose, appearance.

The patient model is ``models/patient/patient.xml`` (generated with its mesh and blendshapes by
``models/patient/make_head.py``). Its head mesh ``patient_face`` is visual only, so its vertices
can be rewritten freely between frames: ``PatientFace.set_weights`` writes
``V0 + sum_i w_i * dV_i`` into ``model.mesh_vert`` (in the compiled mesh frame, with fresh vertex
normals) and ``PatientFace.upload`` sends the mesh to a renderer's GL context.

The MuJoCo compiler moves a mesh into its own inertial frame (``mesh_pos`` / ``mesh_quat``) and
may in principle reorder or merge vertices, so the file's vertex order is matched to the compiled
mesh at construction (nearest neighbours after undoing the compiler's transform, then the
triangle lists are compared); a correspondence that does not verify raises
``FaceCorrespondenceError``.

Facial Action Units (OpenFace intensities 0..5) map to blendshape weights through
``AU_TO_BLENDSHAPES``: weight = min(1, sum over AUs of intensity / 5 * gain).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from twin.paths import models_dir

BLENDSHAPES: tuple[str, ...] = (
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekSquintLeft", "cheekSquintRight", "eyeBlinkLeft", "eyeBlinkRight",
    "eyeSquintLeft", "eyeSquintRight", "eyeWideLeft", "eyeWideRight",
    "noseSneerLeft", "noseSneerRight", "jawOpen", "mouthClose",
    "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthUpperUpLeft", "mouthUpperUpRight", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthShrugLower", "mouthShrugUpper", "mouthFunnel", "mouthPucker",
    "mouthRollLower", "mouthRollUpper",
)


def _both(stem: str, gain: float = 1.0) -> dict[str, float]:
    return {f"{stem}Left": gain, f"{stem}Right": gain}


# FACS Action Unit -> {blendshape: gain}. The OpenFace AU set (intensity AUs plus AU28), mapped
# the way ARKit-to-FACS tables usually pair them; gains are artistic choices.
AU_TO_BLENDSHAPES: dict[str, dict[str, float]] = {
    "AU01": {"browInnerUp": 1.0},                               # inner brow raiser
    "AU02": _both("browOuterUp"),                               # outer brow raiser
    "AU04": _both("browDown"),                                  # brow lowerer
    "AU05": _both("eyeWide"),                                   # upper lid raiser
    "AU06": _both("cheekSquint"),                               # cheek raiser
    "AU07": _both("eyeSquint"),                                 # lid tightener
    "AU09": _both("noseSneer"),                                 # nose wrinkler
    "AU10": _both("mouthUpperUp"),                              # upper lip raiser
    "AU12": _both("mouthSmile"),                                # lip corner puller
    "AU14": _both("mouthDimple"),                               # dimpler
    "AU15": _both("mouthFrown"),                                # lip corner depressor
    "AU17": {"mouthShrugLower": 1.0},                           # chin raiser
    "AU20": _both("mouthStretch"),                              # lip stretcher
    "AU23": {"mouthRollUpper": 0.5, "mouthRollLower": 0.5},     # lip tightener
    "AU25": {"jawOpen": 0.15, **_both("mouthLowerDown", 0.6)},  # lips part
    "AU26": {"jawOpen": 1.0},                                   # jaw drop
    "AU28": {"mouthRollUpper": 1.0, "mouthRollLower": 1.0},     # lip suck
    "AU45": _both("eyeBlink"),                                  # blink
}

_AU_RE = re.compile(r"^AU0*(\d{1,2})(?:_[rc])?$", re.IGNORECASE)


def canonical_au(name: str) -> str:
    """'AU1', 'AU01', 'au01_r' -> 'AU01'; ValueError for anything not in AU_TO_BLENDSHAPES."""
    m = _AU_RE.match(str(name).strip())
    key = f"AU{int(m.group(1)):02d}" if m else None
    if key not in AU_TO_BLENDSHAPES:
        raise ValueError(f"unknown action unit {name!r}; known: {', '.join(AU_TO_BLENDSHAPES)}")
    return key


def weights_from_aus(aus: Mapping[str, float]) -> dict[str, float]:
    """AU intensities (0..5, OpenFace scale; values outside are clipped) -> blendshape weights.

    Every blendshape in BLENDSHAPES appears in the result (0 when no AU drives it)."""
    out = dict.fromkeys(BLENDSHAPES, 0.0)
    for name, value in aus.items():
        key = canonical_au(name)
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"{name}: intensity {value!r} is not finite")
        v = min(max(v, 0.0), 5.0)
        for shape, gain in AU_TO_BLENDSHAPES[key].items():
            out[shape] += v / 5.0 * gain
    return {k: min(1.0, v) for k, v in out.items()}


class FaceCorrespondenceError(ValueError):
    """The compiled face mesh and the blendshape file do not describe the same vertices."""


def blendshape_path() -> Path:
    return models_dir() / "patient" / "blendshapes.npz"


def patient_xml_path() -> Path:
    return models_dir() / "patient" / "patient.xml"


def _quat_mat(q: np.ndarray) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=float))
    return m.reshape(3, 3)


HEAD_JOINTS = {
    "head_yaw": "patient_neck_yaw", "head_pitch": "patient_neck_pitch", "head_roll": "patient_neck_roll",
    "posture": "patient_torso_pitch",
}
EYE_JOINTS = {
    "gaze_yaw": ("patient_eye_left_yaw", "patient_eye_right_yaw"),
    "gaze_pitch": ("patient_eye_left_pitch", "patient_eye_right_pitch"),
}


class PatientFace:
    """Blendshape deformation and posing of a compiled patient model.

    ``prefix`` is the name prefix the patient's elements carry when the patient was attached
    into a scene under one (e.g. ``"patient/"``)."""

    #: nearest-neighbour tolerance (m) between compiled and file vertices
    TOLERANCE = 2e-5

    def __init__(self, model: mujoco.MjModel, prefix: str = "", blendshapes: str | Path | None = None):
        self.model = model
        self.prefix = prefix
        name = prefix + "patient_face"
        self.mesh_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MESH, name)
        if self.mesh_id < 0:
            raise ValueError(f"model has no mesh named {name!r}")
        with np.load(blendshape_path() if blendshapes is None else blendshapes) as z:
            v0_file = np.asarray(z["V0"], dtype=float)
            faces_file = np.asarray(z["faces"], dtype=np.int64)
            names = tuple(str(n) for n in z["names"])
            deltas = np.asarray(z["deltas"], dtype=float)
        if names != BLENDSHAPES:
            raise FaceCorrespondenceError(f"blendshape names in the file differ from BLENDSHAPES: {names}")
        if deltas.shape != (len(names), *v0_file.shape):
            raise FaceCorrespondenceError(f"deltas shape {deltas.shape} does not match V0 {v0_file.shape}")
        m = model
        i = self.mesh_id
        self._vadr, self._nv = int(m.mesh_vertadr[i]), int(m.mesh_vertnum[i])
        self._fadr, self._nf = int(m.mesh_faceadr[i]), int(m.mesh_facenum[i])
        self._nadr, self._nn = int(m.mesh_normaladr[i]), int(m.mesh_normalnum[i])
        compiled = np.array(m.mesh_vert[self._vadr:self._vadr + self._nv], dtype=float)
        # The compiler stores vertices in the mesh's own frame: scale * v_file = R c + pos.
        rot = _quat_mat(m.mesh_quat[i])
        scale = np.array(m.mesh_scale[i], dtype=float)
        pos = np.array(m.mesh_pos[i], dtype=float)
        expected = (v0_file * scale - pos) @ rot  # file vertices in the compiled frame
        self.index = self._match(compiled, expected)
        faces_c = np.array(m.mesh_face[self._fadr:self._fadr + self._nf], dtype=np.int64)
        if not np.array_equal(_canonical_tris(self.index[faces_c]), _canonical_tris(faces_file)):
            raise FaceCorrespondenceError(
                "the compiled face triangles do not match the blendshape file's triangles: the "
                "file's vertex order does not correspond to the mesh")
        self._faces = faces_c
        self._facenormal = np.array(m.mesh_facenormal[self._fadr:self._fadr + self._nf], dtype=np.int64)
        # vertex <- incident faces as one sparse sum (np.add.at is ~10x slower per frame)
        from scipy.sparse import csr_matrix

        nf = len(faces_c)
        self._incidence = csr_matrix((np.ones(3 * nf), (faces_c.T.ravel(), np.tile(np.arange(nf), 3))),
                                     shape=(self._nv, nf))
        self._normal_slot = self._facenormal.ravel()
        self._normal_vertex = faces_c.ravel()
        self.v0 = compiled  # the compiled rest vertices, exactly as compiled
        self._v0_base = compiled
        self._to_compiled = lambda d: (d * scale) @ rot  # a file-frame offset into the compiled frame
        self._v0_file = v0_file[self.index]  # file vertices in the compiled order
        self.shape = "oval"
        self._shaped = {"oval": compiled}
        # deltas into the compiled frame and order
        self._deltas = ((deltas[:, self.index, :] * scale) @ rot).reshape(len(names), -1)
        self._name_index = {n: k for k, n in enumerate(names)}
        self.weights: dict[str, float] = dict.fromkeys(BLENDSHAPES, 0.0)
        self._write(self.v0)

    def _match(self, compiled: np.ndarray, expected: np.ndarray) -> np.ndarray:
        from scipy.spatial import cKDTree

        if len(compiled) != len(expected):
            raise FaceCorrespondenceError(
                f"compiled face mesh has {len(compiled)} vertices, the blendshape file {len(expected)}")
        dist, idx = cKDTree(expected).query(compiled)
        worst = float(dist.max())
        if worst > self.TOLERANCE:
            raise FaceCorrespondenceError(
                f"compiled face vertex {int(dist.argmax())} is {worst * 1e3:.3f} mm from the nearest "
                f"blendshape-file vertex (tolerance {self.TOLERANCE * 1e3:.3f} mm)")
        if len(np.unique(idx)) != len(idx):
            raise FaceCorrespondenceError("the vertex correspondence is not one-to-one")
        return idx

    # --- blendshapes --------------------------------------------------------------------------
    def set_weights(self, weights: Mapping[str, float]) -> None:
        """Write V0 + sum w dV into the model's face mesh. Names absent from ``weights`` are 0."""
        w = np.zeros(len(BLENDSHAPES))
        for name, value in weights.items():
            k = self._name_index.get(name)
            if k is None:
                raise ValueError(f"unknown blendshape {name!r}")
            v = float(value)
            if not math.isfinite(v) or not 0.0 <= v <= 1.0:
                raise ValueError(f"blendshape {name}: weight {value!r} is not in [0, 1]")
            w[k] = v
        active = np.nonzero(w)[0]
        verts = self.v0 if len(active) == 0 else self.v0 + (w[active] @ self._deltas[active]).reshape(-1, 3)
        self._write(verts)
        self.weights = {n: float(w[k]) for n, k in self._name_index.items()}

    def set_shape(self, name: str, write: bool = True) -> None:
        """Reshape the rest face (``FACE_SHAPES``); the blendshapes act on the new rest face and the
        current weights are written again (``write`` False: left to the next ``set_weights``)."""
        if name not in FACE_SHAPES:
            raise ValueError(f"unknown face shape {name!r}; choose from {', '.join(FACE_SHAPES)}")
        if name == self.shape:
            return
        self.shape = name
        if name not in self._shaped:
            self._shaped[name] = self._v0_base + self._to_compiled(shape_offset(self._v0_file, name))
        self.v0 = self._shaped[name]
        if write:
            self.set_weights(self.weights)

    def _write(self, verts: np.ndarray) -> None:
        m = self.model
        m.mesh_vert[self._vadr:self._vadr + self._nv] = verts
        # smooth, area-weighted vertex normals, scattered into the compiler's normal layout
        tri = verts[self._faces]
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        vn = self._incidence @ fn
        vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
        normals = m.mesh_normal[self._nadr:self._nadr + self._nn]  # a view: written in place
        normals[self._normal_slot] = vn[self._normal_vertex]

    def current_vertices(self) -> np.ndarray:
        return np.array(self.model.mesh_vert[self._vadr:self._vadr + self._nv], dtype=float)

    def upload(self, renderer: mujoco.Renderer) -> None:
        """Send the deformed mesh to ``renderer``'s GL context (``mujoco.Renderer._mjr_context``)."""
        ctx = getattr(renderer, "_mjr_context", None)
        if ctx is None:
            raise TypeError("renderer has no _mjr_context (expected a mujoco.Renderer)")
        mujoco.mjr_uploadMesh(self.model, ctx, self.mesh_id)

    # --- pose ---------------------------------------------------------------------------------
    def _joint(self, name: str) -> int:
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, self.prefix + name)
        if jid < 0:
            raise ValueError(f"model has no joint {self.prefix + name!r}")
        return jid

    def set_pose(self, data: mujoco.MjData, *, head_yaw: float = 0.0, head_pitch: float = 0.0,
                 head_roll: float = 0.0, gaze_yaw: float = 0.0, gaze_pitch: float = 0.0,
                 posture: float = 0.0) -> None:
        """Write the patient's joint positions (rad), clamped to the joint ranges.

        Positive yaw turns to the patient's left, positive pitch looks up, positive roll tilts
        the head towards the left shoulder, positive posture slumps the torso forward. Gaze
        angles are eye-in-head. Velocities are zeroed; call ``mujoco.mj_forward`` afterwards."""
        values = dict(head_yaw=head_yaw, head_pitch=head_pitch, head_roll=head_roll, posture=posture)
        targets = [(HEAD_JOINTS[k], v) for k, v in values.items()]
        for key, v in (("gaze_yaw", gaze_yaw), ("gaze_pitch", gaze_pitch)):
            targets += [(j, v) for j in EYE_JOINTS[key]]
        for name, value in targets:
            v = float(value)
            if not math.isfinite(v):
                raise ValueError(f"{name}: {value!r} is not finite")
            jid = self._joint(name)
            lo, hi = self.model.jnt_range[jid]
            if self.model.jnt_limited[jid]:
                v = min(max(v, lo), hi)
            data.qpos[self.model.jnt_qposadr[jid]] = v
            data.qvel[self.model.jnt_dofadr[jid]] = 0.0


def _canonical_tris(f: np.ndarray) -> np.ndarray:
    """Triangles rotated so the smallest index comes first (orientation kept), rows sorted."""
    f = np.asarray(f, dtype=np.int64)
    k = np.argmin(f, axis=1)
    rows = np.arange(len(f))[:, None]
    rolled = f[rows, (k[:, None] + np.arange(3)[None, :]) % 3]
    order = np.lexsort(rolled.T[::-1])
    return rolled[order]


# --- face shapes ------------------------------------------------------------------------------
# Three rest faces on one topology (so every blendshape applies): the generated head ("oval"), a
# broad, full-cheeked, short-chinned younger face ("broad"), and a narrow, longer older face with
# hollow cheeks and jowls at the jaw line ("narrow_older"). The offsets leave the eye band, the
# crown under the hair and the neck where they are, so the eyeballs, hair and torso still fit;
# the proportions are artistic choices within adult face-shape variation (assumption).
FACE_SHAPES: tuple[str, ...] = ("oval", "broad", "narrow_older")
_SHAPE = {  # lower-face width scale, lower-face length scale, cheek fullness (m, forward), jowl drop (m)
    "oval": (1.0, 1.0, 0.0, 0.0),
    "broad": (1.14, 0.94, 0.0045, 0.0),
    "narrow_older": (0.88, 1.08, -0.0040, 0.0035),
}


def _ramp(x: np.ndarray, a: float, b: float) -> np.ndarray:
    """0 below ``a``, 1 above ``b``, smooth in between."""
    t = np.clip((x - a) / (b - a), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def shape_offset(v: np.ndarray, name: str) -> np.ndarray:
    """Per-vertex offset (m, head frame: −x forward, +z up, origin between the eyes) that turns the
    generated head into face shape ``name``."""
    width, length, cheek, jowl = _SHAPE[name]
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    below = _ramp(-z, 0.015, 0.04) * (1.0 - _ramp(-z, 0.13, 0.17))  # below the eyes, above the neck
    front = 1.0 - _ramp(x, 0.03, 0.07)  # the face, not the back of the skull
    w = below * front
    out = np.zeros_like(v)
    out[:, 1] = (width - 1.0) * y * w
    out[:, 2] = (length - 1.0) * (z + 0.015) * w
    cheeks = np.exp(-(((np.abs(y) - 0.038) / 0.016) ** 2 + ((z + 0.045) / 0.022) ** 2)) * w
    out[:, 0] -= cheek * cheeks
    jaw = np.exp(-(((np.abs(y) - 0.045) / 0.018) ** 2 + ((z + 0.085) / 0.02) ** 2)) * w
    out[:, 2] -= jowl * jaw
    out[:, 1] += np.sign(y) * 0.6 * jowl * jaw
    return out


# --- appearance -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Appearance:
    skin_rgb: tuple[float, float, float]
    hair: bool = True
    hair_rgb: tuple[float, float, float] = (0.24, 0.16, 0.10)
    iris_rgb: tuple[float, float, float] = (0.33, 0.22, 0.12)
    shape: str = "oval"  # FACE_SHAPES; set on the mesh by PatientFace.set_shape


# Skin tones are loosely spaced along the Fitzpatrick I..VI range; all artistic choices. The face
# shapes: fitted appearances on "oval" and "broad", the never-fitted ones on "narrow_older".
APPEARANCES: dict[str, Appearance] = {
    "fair_blond": Appearance((0.95, 0.80, 0.72), True, (0.78, 0.62, 0.36), (0.30, 0.46, 0.62)),
    "light_brown": Appearance((0.89, 0.72, 0.61), True, (0.33, 0.22, 0.13), (0.38, 0.30, 0.18), "broad"),
    "olive_black": Appearance((0.76, 0.58, 0.43), True, (0.08, 0.07, 0.06), (0.25, 0.17, 0.09), "narrow_older"),
    "brown_grey": Appearance((0.56, 0.39, 0.27), True, (0.55, 0.54, 0.52), (0.22, 0.14, 0.08)),
    "dark_bald": Appearance((0.36, 0.24, 0.17), False, (0.05, 0.04, 0.04), (0.16, 0.10, 0.06), "narrow_older"),
    "deep_black": Appearance((0.27, 0.18, 0.13), True, (0.04, 0.035, 0.03), (0.14, 0.09, 0.05), "broad"),
}


def _check_rgb(name: str, rgb) -> np.ndarray:
    a = np.asarray(rgb, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or a.min() < 0 or a.max() > 1:
        raise ValueError(f"{name} must be three values in [0, 1], got {rgb!r}")
    return a


def apply_appearance(model: mujoco.MjModel, appearance: Appearance, prefix: str = "") -> None:
    """Recolour a compiled patient model: skin, hair (hidden with alpha 0 when ``hair`` is False)
    and irises."""
    if appearance.shape not in FACE_SHAPES:
        raise ValueError(f"unknown face shape {appearance.shape!r}; choose from {', '.join(FACE_SHAPES)}")
    skin = _check_rgb("skin_rgb", appearance.skin_rgb)
    hair = _check_rgb("hair_rgb", appearance.hair_rgb)
    iris = _check_rgb("iris_rgb", appearance.iris_rgb)

    def mat(name: str) -> int:
        mid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, prefix + name)
        if mid < 0:
            raise ValueError(f"model has no material {prefix + name!r}")
        return mid

    for name in ("patient_skin", "patient_skin_plain"):
        model.mat_rgba[mat(name), :3] = skin
    alpha = 1.0 if appearance.hair else 0.0
    model.mat_rgba[mat("patient_hair")] = (*hair, alpha)
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, prefix + "patient_hair")
    if gid < 0:
        raise ValueError(f"model has no geom {prefix + 'patient_hair'!r}")
    model.geom_rgba[gid] = (*hair, alpha)
    model.mat_rgba[mat("patient_iris"), :3] = iris
