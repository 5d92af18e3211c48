"""The robot perceives the patient: frames from its eye camera, and a face extractor trained on
the project's own renders.

The camera (``eye_fovea``, in the twin's left eye, 20° field of view) looks where the robot's
eye looks, so gaze that drifts off the patient loses the face. Frames are rendered off-screen
at ``FRAME`` × ``FRAME`` pixels: at the interview distance (1.0 m from the robot's eye to the
patient's face, 3.7 mm a pixel) the face is about 40 px wide and the head about 70 px from chin
to crown, enough for head pose, jaw and lids, and a frame costs 20–30 ms on software GL
(``ameca-sim bench perception``), paid for each of the 8 frames of every window of every turn
of the renderer swap. The eyes are about 7 px wide, and the iris moves
about 2 px over the gaze range: too little for the extractor to read eye-in-head gaze
(``evaluate`` reports it at chance). Gaze is read from a second view instead: the right eye's
6° fovea (``GAZE_CAMERA``, 1.1 mm a pixel), which fixates the patient's eyes, read by the gaze
reader (``GazeReader``, retrained by ``python -m twin.perception train-gaze``).

The extractor is a small convolutional network (``FaceExtractor``, 0.33 M weights stored as
float16, 0.65 MB in ``twin/data/face_extractor.pt``, retrained by ``python -m twin.perception
train``) fitted to
renders whose truth is known: the patient's blendshape weights (read out as the action units
that drive them, ``AUS``), head pose, eye-in-head gaze and posture, with the robot's gaze
jittered around the face and turned away from it on a share of frames (no face). It gives, per
frame: a face-found probability, AU intensities (0..5), gaze yaw / pitch, head yaw / pitch /
roll and posture (rad). The face channel's reliability is the extractor's own diagnostics: the
face probability, discounted by how far its reading of the mirrored frame is from the
mirrored reading, calibrated to 1 at the median residual of fresh renders. It is trained on
``TRAIN_APPEARANCES`` under jittered lighting; the accuracy on
``HELDOUT_APPEARANCES`` (skin tones and hair never seen in fitting) and on lighting outside the
training range is reported separately (``evaluate``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FRAME = 96  # pixels, square (see the module docstring)
CAMERA = "eye_fovea"
GAZE_CAMERA = "eye_gaze"  # the right eye's 6° fovea on the patient's eyes
FACE_FOV_DEG, GAZE_FOV_DEG = 20.0, 6.0  # the two views' fields of view (models/scene.xml)
HIDDEN_GROUP = 5  # a geom group the default visual options do not draw
FIXATION_SD = 0.004  # rad, the fovea's fixation without a camera model (the measured one: twin.camera)
GAZE_WEIGHTS_PATH = Path(__file__).resolve().parent / "data" / "gaze_reader.pt"
GAZE_FORMAT = "ameca-sim/gaze-reader/1"
# Action units the extractor reads (OpenFace names; twin.face.AU_TO_BLENDSHAPES drives the mesh):
# inner brow raiser, brow lowerer, cheek raiser + lip corner puller (a smile), lip corner
# depressor, jaw drop, blink.
AUS = ("AU01", "AU04", "AU12", "AU15", "AU26", "AU45")
POSE = ("gaze_yaw", "gaze_pitch", "head_yaw", "head_pitch", "head_roll", "posture")
# Ranges of the truth drawn for training and evaluation (rad): within the patient's joint ranges,
# the spread a seated interviewee shows (assumption).
POSE_RANGE = {"gaze_yaw": (-0.45, 0.45), "gaze_pitch": (-0.3, 0.3), "head_yaw": (-0.6, 0.6),
              "head_pitch": (-0.35, 0.3), "head_roll": (-0.25, 0.25), "posture": (-0.1, 0.35)}
TRAIN_APPEARANCES = ("fair_blond", "light_brown", "brown_grey", "deep_black")
HELDOUT_APPEARANCES = ("olive_black", "dark_bald")
NO_FACE_SHARE = 0.15  # frames in which the robot looks away from the patient
AIM_JITTER = 0.025  # rad, the face camera's aim about the face in fitting (wider than the twin's error)
TRAIN_LIGHT = (0.7, 1.3)  # scale of every light's diffuse term in fitting
HELDOUT_LIGHT = (0.45, 0.6)  # a dimmer room, outside the fitted range
# A mirrored frame shows the mirrored pose: yaw and roll (head and gaze) change sign.
MIRROR = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0])
# κ = face probability × exp(−max(0, residual − r50) / s): 1 for a frame as self-consistent as the
# median fresh render, half at the 90th percentile (r50 and s measured on fresh renders after
# fitting, stored with the weights; these defaults are for weights without them).
RESIDUAL_MEDIAN, RESIDUAL_SCALE = 0.1, 0.1
# The jaw and the lids are what a 96-px face shows best and what the swap reads most (speech,
# blinks): their share of the AU loss is doubled.
AU_LOSS_WEIGHT = {"AU26": 2.0, "AU45": 2.0}
WEIGHTS_PATH = Path(__file__).resolve().parent / "data" / "face_extractor.pt"
WEIGHTS_FORMAT = "ameca-sim/face-extractor/1"


@dataclass
class Truth:
    """What a set of frames shows: (n, 6) AU intensities 0..5, (n, 6) pose (``POSE``, rad), (n,)
    face in view, the appearance and light scale of each frame, and optionally the camera's
    state per frame (``camera``: ``aim`` and ``fixation`` (n, 2) rad, the face camera's and the
    gaze fovea's offsets from their targets; ``speed`` (n,) deg/s, the eye camera's angular speed; ``exposure`` (n,) stops and ``jpeg``
    (n,) quality; frames without it are recorded by a perfect camera aimed with the fitting's
    jitter)."""

    aus: np.ndarray
    pose: np.ndarray
    face: np.ndarray
    appearance: list
    light: np.ndarray
    camera: dict | None = None

    def rows(self, index: slice) -> Truth:
        camera = None if self.camera is None else {k: v[index] for k, v in self.camera.items()}
        return Truth(self.aus[index], self.pose[index], self.face[index], self.appearance[index], self.light[index],
                     camera)


def draw_camera(n: int, rng: np.random.Generator, window: int | None = None, motion=None) -> dict:
    """The camera's state for ``n`` frames (``Truth.camera``). With ``window``, frames come in
    windows of that many that share one exposure error and JPEG quality and follow one measured
    stretch of the twin's eye motion (``twin.camera.Motion``); without, every frame draws its own
    (fitting: the measured speeds, and the fitting's aim jitter instead of the fixation error)."""
    from twin.camera import CameraFlaws, Motion

    flaws = CameraFlaws()
    motion = motion or Motion()
    if window is None:
        offset, speed = motion.draw(rng, n, consecutive=False)
        aim = rng.normal(0.0, AIM_JITTER, (n, 2))
        exposure = rng.normal(0.0, flaws.exposure_sd_stops, n)
        jpeg = rng.integers(flaws.jpeg_quality[0], flaws.jpeg_quality[1] + 1, n)
    else:
        parts = [motion.draw(rng, window) for _ in range(-(-n // window))]
        offset = np.concatenate([p[0] for p in parts])[:n]
        aim = offset
        speed = np.concatenate([p[1] for p in parts])[:n]
        exposure = np.repeat(rng.normal(0.0, flaws.exposure_sd_stops, len(parts)), window)[:n]
        jpeg = np.repeat(rng.integers(flaws.jpeg_quality[0], flaws.jpeg_quality[1] + 1, len(parts)), window)[:n]
    return {"aim": aim, "fixation": offset, "speed": speed, "exposure": exposure, "jpeg": jpeg.astype(float)}


INTERVIEW_SHARE = 0.5  # draws shaped like an interview (below), the rest uniform over the ranges
INTERVIEW_AU_MAX = 2.0  # an interviewee's AU intensities are mostly below 2 (assumption)
INTERVIEW_HEAD_SD = 0.12  # rad, head pose about frontal (assumption)
# An interviewee's jaw and lids (control.interview.perceived drives them the same way): talking on
# a share of frames, the jaw open at a syllable up to SPEECH_JAW_MAX, resting below REST_JAW_MAX
# in a pause; a frame caught in a blink shows the lid's phase, up to BLINK_AU45 (assumptions).
SPEECH_JAW_MAX, REST_JAW_MAX, TALKING_SHARE = 1.5, 0.3, 0.75
BLINK_AU45, BLINK_FRAME_SHARE = 5.0, 0.1
INTERVIEW_AVERT = (0.35, -0.1)  # eye yaw (either side) and pitch of an averted gaze (rad)


def draw_truth(n: int, rng: np.random.Generator, appearances=TRAIN_APPEARANCES, light=TRAIN_LIGHT,
               camera: bool = True, interview_share: float = INTERVIEW_SHARE, window: int | None = None) -> Truth:
    """``n`` random patient states. A share ``interview_share`` is shaped like an interview (AUs
    0..2, the jaw talking or resting and the lids blinking as an interviewee's do, the head near
    frontal, gaze on the robot or averted to one side); the rest is uniform
    over ``POSE_RANGE`` with AUs 0..5. Each AU is off with probability 0.4. ``camera``: the
    camera's flaws (``draw_camera``; in windows of ``window`` frames sharing one light when
    given)."""
    interview = rng.random(n) < interview_share
    top = np.where(interview, INTERVIEW_AU_MAX, 5.0)[:, None]
    aus = np.where(rng.random((n, len(AUS))) < 0.4, 0.0, rng.random((n, len(AUS))) * top)
    u = rng.random((n, 4))
    jaw = np.where(u[:, 0] < TALKING_SHARE, SPEECH_JAW_MAX * np.abs(np.sin(np.pi * u[:, 1])), REST_JAW_MAX * u[:, 1])
    blink = np.where(u[:, 2] < BLINK_FRAME_SHARE, BLINK_AU45 * np.sin(np.pi * u[:, 3]), 0.0)
    aus[interview, AUS.index("AU26")] = jaw[interview]
    aus[interview, AUS.index("AU45")] = blink[interview]
    lo = np.array([POSE_RANGE[k][0] for k in POSE])
    hi = np.array([POSE_RANGE[k][1] for k in POSE])
    pose = lo + (hi - lo) * rng.random((n, len(POSE)))
    near = np.clip(rng.normal(0.0, INTERVIEW_HEAD_SD, (n, 3)), lo[2:5], hi[2:5])
    averted = rng.random(n) < 0.4
    side = rng.choice([-1.0, 1.0], n)
    gaze = np.where(averted[:, None], np.stack([side * INTERVIEW_AVERT[0], np.full(n, INTERVIEW_AVERT[1])], 1),
                    rng.normal(0.0, 0.04, (n, 2)))
    pose[interview, 0:2] = gaze[interview]
    pose[interview, 2:5] = near[interview]
    face = rng.random(n) >= NO_FACE_SHARE
    if window is None:
        names = [appearances[int(i)] for i in rng.integers(len(appearances), size=n)]
        lights = rng.uniform(*light, n)
    else:
        k = -(-n // window)
        names = [appearances[int(i)] for i in np.repeat(rng.integers(len(appearances), size=k), window)[:n]]
        lights = np.repeat(rng.uniform(*light, k), window)[:n]
    return Truth(aus, pose, face, names, lights, draw_camera(n, rng, window) if camera else None)


class Rig:
    """The interview scene with the patient's face, rendering what the robot's eye camera sees."""

    def __init__(self):
        import mujoco

        from twin.face import PatientFace
        from twin.scene import PATIENT_EYES, InterviewScene

        self.scene = InterviewScene(shadows=False)
        m = self.scene.model
        # an off-screen buffer of the frame's size: software GL clears and reads the whole buffer;
        # no multisampling and no floor reflection (neither is in view of a face crop): 26 -> 9 ms
        # a frame on software GL
        m.vis.global_.offwidth = m.vis.global_.offheight = FRAME
        m.vis.quality.offsamples = 0
        self.face = PatientFace(m)
        self.scene.before_render.append(self.face.upload)
        # The robot's own geoms are never in its eyes' views (the frames are the same pixel for
        # pixel without them): moved to a geom group the renderer leaves out, 3 ms a frame less.
        robot = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0
                 and not m.body(m.geom_bodyid[g]).name.startswith("patient")]
        m.geom_group[robot] = HIDDEN_GROUP
        self.base_diffuse = m.light_diffuse.copy()
        self.base_headlight = m.vis.headlight.diffuse.copy()
        # The eye's aim at the patient's face: the eye's centre does not move with its own
        # joints, and the rest of the robot stays at its zero pose in the rig.
        eye = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "eye_left")
        v = np.asarray(PATIENT_EYES, float) + np.array([0.0, 0.0, -0.03]) - self.scene.data.xpos[eye]
        self._aim = (math.atan2(v[1], v[0]), math.atan2(-v[2], math.hypot(v[0], v[1])))  # +pitch looks down
        self._eye = []  # (qpos address, low, high) of the eye's yaw and pitch joints
        for k in ("yaw", "pitch"):
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"eye_left_{k}")
            self._eye.append((int(m.jnt_qposadr[j]), *m.jnt_range[j]))
        self._right = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "eye_right")
        self._right_joints = []
        for k in ("yaw", "pitch"):
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"eye_right_{k}")
            self._right_joints.append((int(m.jnt_qposadr[j]), *m.jnt_range[j]))
        self._eye_mid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "patient_eye_mid")

    def _look(self, yaw_offset: float, pitch_offset: float) -> None:
        """Point the robot's left eye at the patient's face, plus an offset (rad), within its range."""
        for (adr, lo, hi), aim, offset in zip(self._eye, self._aim, (yaw_offset, pitch_offset)):
            self.scene.data.qpos[adr] = float(np.clip(aim + offset, lo, hi))

    def _fixate(self, yaw_offset: float, pitch_offset: float) -> None:
        """Point the robot's right eye (the gaze fovea) at the patient's eye midpoint, plus an
        offset (rad): the fovea fixates the eyes the face camera found (kinematics are current)."""
        data = self.scene.data
        v = data.site_xpos[self._eye_mid] - data.xpos[self._right]
        aim = (math.atan2(v[1], v[0]), math.atan2(-v[2], math.hypot(v[0], v[1])))  # +pitch looks down
        for (adr, lo, hi), a, offset in zip(self._right_joints, aim, (yaw_offset, pitch_offset)):
            data.qpos[adr] = float(np.clip(a + offset, lo, hi))

    def render(self, truth: Truth, rng: np.random.Generator, fovea: bool = False,
               fovea_rng: np.random.Generator | None = None):
        """(n, FRAME, FRAME, 3) uint8 frames of ``truth``; the robot's gaze is off the face by
        ``truth.camera["aim"]`` (without a camera state: a few degrees of jitter), or looks 15-30°
        away where ``truth.face`` is False. With ``fovea``, also the gaze fovea's frames
        (``GAZE_CAMERA``, the same size), fixating the patient's eyes off by
        ``truth.camera["fixation"]`` (without: within ``FIXATION_SD``, drawn from ``fovea_rng``
        when given, so the face frames are those of the same call without the fovea): returns
        (frames, fovea frames). With a camera state, every frame goes through the camera's flaws
        (``twin.camera.CameraFlaws``: blur from the eye's speed, exposure, noise, JPEG)."""
        import mujoco

        from twin.camera import CameraFlaws
        from twin.face import APPEARANCES, apply_appearance, weights_from_aus

        m = self.scene.model
        cam = truth.camera
        flaws = CameraFlaws()
        out = np.empty((len(truth.face), FRAME, FRAME, 3), np.uint8)
        eyes = np.empty_like(out) if fovea else None
        for i in range(len(truth.face)):
            appearance = APPEARANCES[truth.appearance[i]]
            apply_appearance(m, appearance)
            self.face.set_shape(appearance.shape, write=False)  # set_weights below writes the mesh
            m.light_diffuse[:] = self.base_diffuse * truth.light[i]
            m.vis.headlight.diffuse[:] = self.base_headlight * truth.light[i]
            self.face.set_weights(weights_from_aus(dict(zip(AUS, truth.aus[i]))))
            pose = dict(zip(POSE, truth.pose[i]))
            self.face.set_pose(self.scene.data, **pose)
            if not truth.face[i]:
                jitter = rng.choice([-1.0, 1.0], 2) * rng.uniform(0.26, 0.5, 2)
            elif cam is not None:
                jitter = cam["aim"][i]
            else:
                jitter = rng.normal(0.0, AIM_JITTER, 2)
            self._look(*jitter)
            self.scene.forward()
            renderer = self.scene.renderer(FRAME, FRAME)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            out[i] = self.scene.render(CAMERA, FRAME, FRAME)
            state = None
            if cam is not None:
                state = flaws.state(cam["exposure"][i], cam["jpeg"][i], truth.light[i])
                out[i] = flaws.apply(out[i], state, cam["speed"][i], rng, FACE_FOV_DEG)
            if fovea:
                offset = cam["fixation"][i] if cam is not None else (fovea_rng or rng).normal(0.0, FIXATION_SD, 2)
                if not truth.face[i]:  # both eyes turn away together: the fovea leaves the eyes too
                    offset = jitter
                self._fixate(*offset)
                mujoco.mj_kinematics(m, self.scene.data)  # the eye moved; the mesh did not
                mujoco.mj_camlight(m, self.scene.data)
                eyes[i] = self.scene.render(GAZE_CAMERA, FRAME, FRAME)
                if state is not None:
                    eyes[i] = flaws.apply(eyes[i], state, cam["speed"][i], fovea_rng or rng, GAZE_FOV_DEG)
        return (out, eyes) if fovea else out

    def close(self) -> None:
        self.scene.close()


# --- The extractor --------------------------------------------------------------------------------


def _network(outputs: int):
    import torch
    from torch import nn

    class FaceExtractor(nn.Module):
        """Five conv layers with batch norm (3 → 16 → 32 → 64 → 64 → 64 channels, 96 → 6 px),
        one hidden layer of 96, and 1 + 6 + 6 outputs: face logit, AUs / 5, pose (rad)."""

        def __init__(self):
            super().__init__()

            def block(i, o, k, stride):
                return [nn.Conv2d(i, o, k, stride, k // 2, bias=False), nn.BatchNorm2d(o), nn.SiLU()]

            self.features = nn.Sequential(*block(3, 16, 5, 2), *block(16, 32, 3, 2), *block(32, 64, 3, 1),
                                          *block(64, 64, 3, 2), *block(64, 64, 3, 2))
            self.head = nn.Sequential(nn.Flatten(), nn.Linear(64 * 6 * 6, 96), nn.SiLU(), nn.Linear(96, outputs))

        def forward(self, frames: torch.Tensor) -> torch.Tensor:
            return self.head(self.features(frames))

    return FaceExtractor


def _inputs(frames: np.ndarray):
    import torch

    x = torch.as_tensor(np.ascontiguousarray(frames), dtype=torch.float32).permute(0, 3, 1, 2) / 255.0
    # the room's brightness and contrast are not features (a dark face is a low-contrast one)
    x = x - x.mean(dim=(1, 2, 3), keepdim=True)
    return x / (x.std(dim=(1, 2, 3), keepdim=True) + 0.02)


def _targets(truth: Truth):
    import torch

    return (torch.as_tensor(truth.face, dtype=torch.float32), torch.as_tensor(truth.aus / 5.0, dtype=torch.float32),
            torch.as_tensor(truth.pose, dtype=torch.float32))


class Extractor:
    """The trained face extractor (``load``, or ``fit`` on renders)."""

    def __init__(self, seed: int = 0):
        self.net = _seeded_network(1 + len(AUS) + len(POSE), seed)
        self.meta: dict = {}

    def __call__(self, frames: np.ndarray) -> dict[str, np.ndarray]:
        """Per frame: ``face_confidence`` (0..1: the face-found probability), ``aus`` (n, 6)
        intensities 0..5, ``pose`` (n, 6) in rad (``POSE``), ``residual`` / ``au_residual`` (how
        far the reading of the mirrored frame is from the mirrored reading: pose in rad, AUs / 5;
        the extractor's own consistency), ``kappa_face`` / ``kappa_pose`` (each channel's κ,
        ``twin.kappa``: P(face) · P(error within tolerance) from the frame's diagnostics, as
        calibrated by ``calibrate_kappa``; weights without that calibration fall back to the
        face probability × exp(−max(0, residual − r50) / s)) and ``reliability`` (= κ_face)."""
        import torch

        from twin.kappa import KappaModel, diagnostics

        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[1:] != (FRAME, FRAME, 3):
            raise ValueError(f"frames must be (n, {FRAME}, {FRAME}, 3), got {frames.shape}")
        with torch.no_grad():
            x = _inputs(frames)
            both = self.net.eval()(torch.cat([x, torch.flip(x, dims=(3,))])).numpy().astype(float)
        y, mirrored = both[:len(frames)], both[len(frames):]
        pose, pose_m = y[:, 1 + len(AUS):], mirrored[:, 1 + len(AUS):] * MIRROR
        residual = np.abs(pose - pose_m).mean(axis=1)
        au_residual = np.abs(y[:, 1:1 + len(AUS)] - mirrored[:, 1:1 + len(AUS)]).mean(axis=1)
        confidence = 1.0 / (1.0 + np.exp(-y[:, 0]))
        out = {"face_confidence": confidence, "aus": np.clip(5.0 * y[:, 1:1 + len(AUS)], 0.0, 5.0), "pose": pose,
               "residual": residual, "au_residual": au_residual}
        model = KappaModel.from_meta(self.meta.get("kappa"))
        if model is None:
            out["kappa_face"] = out["kappa_pose"] = confidence * self.residual_factor(residual)
        else:
            kappa = model.kappa(diagnostics(frames, out), confidence)
            out["kappa_face"], out["kappa_pose"] = kappa["face"], kappa["pose"]
        out["reliability"] = out["kappa_face"]
        return out

    def residual_factor(self, residual: np.ndarray) -> np.ndarray:
        r50 = float(self.meta.get("residual_median", RESIDUAL_MEDIAN))
        scale = float(self.meta.get("residual_scale", RESIDUAL_SCALE))
        return np.exp(-np.maximum(np.asarray(residual, float) - r50, 0.0) / scale)

    def calibrate(self, frames: np.ndarray, truth: Truth) -> None:
        """Set κ's residual median and scale from fresh renders with a face."""
        residual = self(frames)["residual"][truth.face]
        r50, r90 = np.quantile(residual, [0.5, 0.9])
        self.meta["residual_median"] = round(float(r50), 5)
        self.meta["residual_scale"] = round(float(max(r90 - r50, 1e-3) / math.log(2.0)), 5)

    def fit(self, frames: np.ndarray, truth: Truth, epochs: int = 30, seed: int = 0,
            progress=None) -> list[float]:
        """Adam on the face logit (binary cross-entropy) and, on frames with a face, the AUs and
        pose (squared error); returns the loss of each epoch."""
        import torch
        import torch.nn.functional as F

        x = np.asarray(frames)  # uint8; each batch is converted on its own (8 000 frames are 0.9 GB as floats)
        face, aus, pose = _targets(truth)
        au_weight = torch.as_tensor([AU_LOSS_WEIGHT.get(a, 1.0) for a in AUS])

        def batch_loss(idx):
            y = self.net(_inputs(x[idx.numpy()]))
            seen = face[idx]
            loss = F.binary_cross_entropy_with_logits(y[:, 0], seen)
            w = seen[:, None]
            loss = loss + 8.0 * ((y[:, 1:1 + len(AUS)] - aus[idx]).pow(2) * w * au_weight).sum() / w.sum().clamp(min=1.0)
            return loss + 4.0 * ((y[:, 1 + len(AUS):] - pose[idx]).pow(2) * w).sum() / w.sum().clamp(min=1.0)

        return _fit_loop(self.net, len(x), batch_loss, epochs, seed, progress)

    def save(self, path: Path = WEIGHTS_PATH) -> None:
        """float16 weights (0.65 MB), written to a temporary file and renamed."""
        _save_weights(self.net, WEIGHTS_FORMAT, self.meta, path)

    @classmethod
    def load(cls, path: Path = WEIGHTS_PATH) -> Extractor:
        extractor = cls()
        extractor.meta = _load_weights(extractor.net, WEIGHTS_FORMAT, path, "face extractor", "train")
        return extractor


class GazeReader:
    """Eye-in-head gaze (yaw, pitch; rad) from the gaze fovea's frames (``Rig.render(...,
    fovea=True)``): the extractor's network with two outputs, fitted to fovea renders whose gaze
    is known (``train_gaze``; 0.65 MB in ``twin/data/gaze_reader.pt``)."""

    def __init__(self, seed: int = 0):
        self.net = _seeded_network(2, seed)
        self.meta: dict = {}

    def __call__(self, eyes: np.ndarray) -> np.ndarray:
        import torch

        eyes = np.asarray(eyes)
        if eyes.ndim != 4 or eyes.shape[1:] != (FRAME, FRAME, 3):
            raise ValueError(f"fovea frames must be (n, {FRAME}, {FRAME}, 3), got {eyes.shape}")
        with torch.no_grad():
            return self.net.eval()(_inputs(eyes)).numpy().astype(float)

    def fit(self, eyes: np.ndarray, gaze: np.ndarray, epochs: int = 20, seed: int = 0, progress=None) -> list[float]:
        """Adam on the squared gaze error; returns the loss of each epoch."""
        import torch

        target = torch.as_tensor(gaze, dtype=torch.float32)

        def batch_loss(idx):
            return (self.net(_inputs(eyes[idx.numpy()])) - target[idx]).pow(2).sum(1).mean()

        return _fit_loop(self.net, len(eyes), batch_loss, epochs, seed, progress)

    def save(self, path: Path = GAZE_WEIGHTS_PATH) -> None:
        _save_weights(self.net, GAZE_FORMAT, self.meta, path)

    @classmethod
    def load(cls, path: Path = GAZE_WEIGHTS_PATH) -> GazeReader:
        reader = cls()
        reader.meta = _load_weights(reader.net, GAZE_FORMAT, path, "gaze reader", "train-gaze")
        return reader


def _seeded_network(outputs: int, seed: int):
    """A fresh network of ``outputs`` outputs, its weights drawn from ``seed`` (the global torch
    generator is left as it was)."""
    import torch

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return _network(outputs)()


def _fit_loop(net, n: int, batch_loss, epochs: int, seed: int, progress) -> list[float]:
    """Adam (lr 2e-3, cosine schedule) over ``epochs`` shuffles of ``n`` examples in batches of
    64; ``batch_loss(indices)`` gives a batch's mean loss. Returns the loss of each epoch."""
    import torch

    g = torch.Generator().manual_seed(seed)
    optimiser = torch.optim.Adam(net.parameters(), lr=2e-3)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, epochs)
    losses = []
    net.train()
    for epoch in range(epochs):
        order = torch.randperm(n, generator=g)
        total = 0.0
        for start in range(0, n, 64):
            idx = order[start:start + 64]
            loss = batch_loss(idx)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(idx)
        schedule.step()
        losses.append(total / n)
        if progress is not None:
            progress(epoch + 1, losses[-1])
    return losses


def _save_weights(net, fmt: str, meta: dict, path: Path) -> None:
    import io

    import torch

    from twin.atomic import atomic_write_bytes

    state = {k: v.half() for k, v in net.state_dict().items()}
    buffer = io.BytesIO()
    torch.save({"format": fmt, "state": state, "meta": meta}, buffer)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, buffer.getvalue())


def _load_weights(net, fmt: str, path: Path, what: str, command: str) -> dict:
    """Loads ``path`` into ``net``; returns its meta. One-line errors for a missing, corrupt or
    foreign file."""
    import torch

    try:
        saved = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise ValueError(f"{path}: no {what} weights (python -m twin.perception {command})") from None
    except Exception as error:
        raise ValueError(f"{path} is not a readable {what} ({type(error).__name__})") from None
    if not isinstance(saved, dict) or saved.get("format") != fmt:
        raise ValueError(f"{path}: format is not {fmt}")
    try:
        net.load_state_dict({k: v.float() for k, v in saved["state"].items()})
    except (RuntimeError, KeyError, AttributeError) as error:
        raise ValueError(f"{path}: the weights do not fit the {what} ({type(error).__name__})") from None
    return dict(saved.get("meta") or {})


# --- Accuracy -------------------------------------------------------------------------------------


def accuracy(extractor: Extractor, frames: np.ndarray, truth: Truth, gaze: np.ndarray | None = None,
             window: int | None = None, out: dict | None = None) -> dict:
    """Head-pose and gaze error (degrees, mean absolute per angle, frames with a face), each AU's
    correlation with the truth (over all frames and per appearance), face detection accuracy, and
    how well each channel's κ predicts its error (``twin.kappa.predicts``: per frame with a face
    found and, with ``window``, per window of that many frames: the window's mean κ and mean
    error over its frames with a face found); with ``gaze`` (the gaze reader's yaw and pitch from
    the fovea), its error and correlation too."""
    from twin.kappa import CHANNELS, TOLERANCE, calibration, frame_errors, predicts

    out = extractor(frames) if out is None else out
    seen = truth.face
    err = np.degrees(np.abs(out["pose"][seen] - truth.pose[seen]))
    result = {"frames": int(len(seen)), "frames_with_face": int(seen.sum()),
              "face_detection_accuracy": float(np.mean((out["face_confidence"] > 0.5) == seen))}
    for k, name in enumerate(POSE):
        result[f"{name}_error_deg"] = float(err[:, k].mean())
    for k, name in enumerate(AUS):
        result[f"{name}_r"] = _r(out["aus"][seen, k], truth.aus[seen, k])
    names = np.asarray(truth.appearance)
    result["au_r_by_appearance"] = {str(a): {name: _r(out["aus"][seen & (names == a), k], truth.aus[seen & (names == a), k])
                                             for k, name in enumerate(AUS)}
                                    for a in sorted(set(truth.appearance)) if (seen & (names == a)).sum() > 2}
    found = seen & (out["face_confidence"] > 0.5)
    errors = frame_errors(out["aus"], out["pose"], truth.aus, truth.pose)
    result["look_share"] = float(seen.mean())
    result["kappa"], result["calibration"] = {}, {}
    for channel in CHANNELS:
        kappa = out[f"kappa_{channel}"]
        entry = {"frame": predicts(kappa[found], errors[channel][found]),
                 "kappa_mean": float(kappa[found].mean()) if found.any() else 0.0,
                 "error_mean": float(errors[channel][found].mean()) if found.any() else 0.0}
        if window:
            w = len(seen) // window
            f = found[:w * window].reshape(w, window)
            ok = f.any(1)
            n = np.maximum(f.sum(1), 1)
            k_w = (kappa[:w * window].reshape(w, window) * f).sum(1) / n
            e_w = (errors[channel][:w * window].reshape(w, window) * f).sum(1) / n
            entry["window"] = predicts(k_w[ok], e_w[ok])
        result["kappa"][channel] = entry
        result["calibration"][channel] = calibration(kappa[found], errors[channel][found] <= TOLERANCE[channel])
    if gaze is not None:
        for k, name in enumerate(("gaze_yaw", "gaze_pitch")):
            result[f"fovea_{name}_error_deg"] = float(np.degrees(np.abs(gaze[seen, k] - truth.pose[seen, k])).mean())
            result[f"fovea_{name}_r"] = _r(gaze[seen, k], truth.pose[seen, k])
    result["kappa_by_appearance"] = {str(a): float(out["kappa_face"][found & (names == a)].mean())
                                     for a in sorted(set(truth.appearance)) if (found & (names == a)).any()}
    return result


def _r(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a, b)[0, 1]) if len(a) > 2 and a.std() > 0 and b.std() > 0 else 0.0


CALIBRATION_FRAMES = 400


def train(n_frames: int = 8000, epochs: int = 30, seed: int = 0, out: Path = WEIGHTS_PATH,
          log=print) -> Extractor:
    """Renders ``n_frames`` training frames, fits the extractor and saves it to ``out``."""
    rng = np.random.default_rng([seed, 0xFACE])
    rig = Rig()
    try:
        truth = draw_truth(n_frames, rng)
        start = time.perf_counter()
        frames = rig.render(truth, rng)
        log(f"rendered {n_frames} training frames in {time.perf_counter() - start:.0f} s")
    finally:
        rig.close()
    extractor = Extractor(seed)
    start = time.perf_counter()
    losses = extractor.fit(frames, truth, epochs, seed,
                           progress=lambda e, loss: log(f"epoch {e}/{epochs}: loss {loss:.4f}") if e % 5 == 0 else None)
    extractor.meta = {"frames": n_frames, "epochs": epochs, "seed": seed, "final_loss": round(losses[-1], 5),
                      "train_appearances": list(TRAIN_APPEARANCES), "fit_s": round(time.perf_counter() - start, 1)}
    rig = Rig()
    try:  # the fallback κ's residual calibration on fresh renders of the training appearances
        truth = draw_truth(min(CALIBRATION_FRAMES, max(64, n_frames // 5)), rng)
        extractor.calibrate(rig.render(truth, rng), truth)
    finally:
        rig.close()
    calibrate_kappa(extractor, min(KAPPA_CALIBRATION_FRAMES, max(128, n_frames // 5)), seed, log)
    extractor.save(out)
    log(f"fitted in {extractor.meta['fit_s']} s; wrote {out}")
    return extractor


def train_gaze(n_frames: int = 6000, epochs: int = 20, seed: int = 0, out: Path = GAZE_WEIGHTS_PATH,
               log=print) -> GazeReader:
    """Renders ``n_frames`` fovea frames of the training appearances, fits the gaze reader to
    their eye-in-head gaze and saves it to ``out``."""
    rng = np.random.default_rng([seed, 0x6A2E])
    rig = Rig()
    try:
        truth = draw_truth(n_frames, rng)
        start = time.perf_counter()
        _, eyes = rig.render(truth, rng, fovea=True)
        log(f"rendered {n_frames} fovea frames in {time.perf_counter() - start:.0f} s")
    finally:
        rig.close()
    reader = GazeReader(seed)
    start = time.perf_counter()
    seen = truth.face  # frames where the robot looks away show no eyes: nothing to fit
    losses = reader.fit(eyes[seen], truth.pose[seen, :2], epochs, seed,
                        progress=lambda e, loss: log(f"epoch {e}/{epochs}: loss {loss:.5f}") if e % 5 == 0 else None)
    reader.meta = {"frames": n_frames, "epochs": epochs, "seed": seed, "final_loss": round(losses[-1], 6),
                   "train_appearances": list(TRAIN_APPEARANCES), "fit_s": round(time.perf_counter() - start, 1)}
    reader.save(out)
    log(f"fitted in {reader.meta['fit_s']} s; wrote {out}")
    return reader


EVALUATION_WINDOW = 8  # frames per evaluation window: a turn's face window


def interview_renders(rig: Rig, n_frames: int, rng: np.random.Generator, appearances, light,
                      fovea: bool = True):
    """Interview-shaped frames in windows of ``EVALUATION_WINDOW`` (one appearance, light,
    exposure and stretch of the twin's measured eye motion per window), through the camera's
    flaws: (truth, frames, fovea frames or None)."""
    truth = draw_truth(n_frames, rng, appearances, light, camera=True, interview_share=1.0,
                       window=EVALUATION_WINDOW)
    rendered = rig.render(truth, rng, fovea=fovea)
    return (truth, *rendered) if fovea else (truth, rendered, None)


KAPPA_CALIBRATION_FRAMES = 1600


def calibrate_kappa(extractor: Extractor, n_frames: int = KAPPA_CALIBRATION_FRAMES, seed: int = 0,
                    log=print) -> dict | None:
    """Fits each channel's κ (``twin.kappa.KappaModel``) to fresh interview-shaped renders of the
    training appearances under the training lights, through the camera's flaws; stores it in the
    extractor's meta and returns it."""
    from twin.kappa import KappaModel, diagnostics, frame_errors

    rng = np.random.default_rng([seed, 0xCA1B])
    rig = Rig()
    try:
        truth, frames, _ = interview_renders(rig, n_frames, rng, TRAIN_APPEARANCES, TRAIN_LIGHT, fovea=False)
    finally:
        rig.close()
    out = extractor(frames)
    found = truth.face & (out["face_confidence"] > 0.5)
    try:
        model = KappaModel.fit(diagnostics(frames, out), frame_errors(out["aus"], out["pose"], truth.aus, truth.pose),
                               found)
    except ValueError as error:  # an extractor that finds too few faces keeps the fallback κ, and says so
        extractor.meta.pop("kappa", None)
        log(f"κ not calibrated: {error}")
        return None
    extractor.meta["kappa"] = model.params
    extractor.meta["kappa_frames"] = int(n_frames)
    log(f"κ calibrated on {int(found.sum())} frames with a face found")
    return model.params


def evaluate(extractor: Extractor | None = None, n_frames: int = 960, seed: int = 1, plot=None) -> dict:
    """Accuracy and κ on fresh interview-shaped renders through the camera's flaws
    (``interview_renders``): the training appearances under the training lighting, the held-out
    appearances (skin tones, hair and a face shape never fitted) under it, and the training
    appearances in a dimmer room. ``plot``: where the κ calibration plot goes."""
    from twin.camera import Motion
    from twin.kappa import calibration_plot

    extractor = extractor or Extractor.load()
    sets = {"train_appearances": (TRAIN_APPEARANCES, TRAIN_LIGHT),
            "heldout_appearances": (HELDOUT_APPEARANCES, TRAIN_LIGHT),
            "heldout_lighting": (TRAIN_APPEARANCES, HELDOUT_LIGHT)}
    reader = GazeReader.load() if Path(GAZE_WEIGHTS_PATH).exists() else None
    rig = Rig()
    try:
        result = {}
        for k, (name, (appearances, light)) in enumerate(sets.items()):
            rng = np.random.default_rng([seed, 0xE7A1, k])
            truth, frames, eyes = interview_renders(rig, n_frames, rng, appearances, light, fovea=reader is not None)
            result[name] = accuracy(extractor, frames, truth, None if reader is None else reader(eyes),
                                    window=EVALUATION_WINDOW)
    finally:
        rig.close()
    motion = Motion()
    for name in result:
        result[name]["fixation_error_rms_deg"] = round(motion.fixation_rms_deg, 3)
    if plot is not None:
        calibration_plot({n: r["calibration"] for n, r in result.items()}, plot)
    return result


TURN_FRAMES = 8  # frames perceived per turn: the dict observation's face window


def bench(frames: int = 64, seed: int = 0) -> dict:
    """Per-frame cost of rendering the robot's eye view and of the extractor (batched as one
    turn's ``TURN_FRAMES``), of the gaze fovea's render and reader, and the per-turn cost of each,
    measured in one run (one torch thread); then one answer's speech synthesised with espeak-ng and analysed (``twin.hearing``)
    per turn. Where espeak-ng is absent that is said, not timed."""
    import shutil

    import torch

    if frames < TURN_FRAMES:
        raise ValueError(f"--frames must be at least {TURN_FRAMES}")
    torch.set_num_threads(1)
    rng = np.random.default_rng(seed)
    extractor = Extractor.load()
    rig = Rig()
    try:
        truth = draw_truth(frames, rng)
        rig.render(draw_truth(2, rng), rng, fovea=True)  # the GL context and buffers exist before timing

        def timed(**kw):  # the faster of two runs of the same frames
            best, out = math.inf, None
            for _ in range(2):
                start = time.perf_counter()
                out = rig.render(truth, np.random.default_rng(seed), **kw)
                best = min(best, (time.perf_counter() - start) / frames)
            return best, out

        render_s, images = timed()
        both_s, (_, eyes) = timed(fovea=True)
        fovea_s = both_s - render_s  # the fovea's own render
    finally:
        rig.close()
    n_timed = frames // TURN_FRAMES * TURN_FRAMES

    def per_frame(read, batch) -> float:
        read(batch[:TURN_FRAMES])
        start = time.perf_counter()
        for k in range(0, frames - TURN_FRAMES + 1, TURN_FRAMES):
            read(batch[k:k + TURN_FRAMES])
        return (time.perf_counter() - start) / n_timed

    extract_s = per_frame(extractor, images)
    result = {"frames": frames, "frame_size": f"{FRAME}x{FRAME}", "render_ms_per_frame": round(1000 * render_s, 2),
              "extract_ms_per_frame": round(1000 * extract_s, 2),
              "video_ms_per_turn": round(1000 * TURN_FRAMES * (render_s + extract_s), 1),
              "extract_share_of_video": round(extract_s / (render_s + extract_s), 3)}
    if Path(GAZE_WEIGHTS_PATH).exists():
        gaze_s = per_frame(GazeReader.load(), eyes)
        result.update({"fovea_render_ms_per_frame": round(1000 * max(fovea_s, 0.0), 2),
                       "gaze_read_ms_per_frame": round(1000 * gaze_s, 2),
                       "fovea_ms_per_turn": round(1000 * TURN_FRAMES * (max(fovea_s, 0.0) + gaze_s), 1)})
    if shutil.which("espeak-ng") is None:
        result["audio"] = "espeak-ng is not installed: speech perception not measured"
        return result
    from twin.hearing import bench_audio

    audio = bench_audio(turns=TURN_FRAMES, seed=seed)
    result.update({k: round(float(v), 1 if k.endswith("ms_per_turn") else 2) for k, v in audio.items()
                   if k != "turns"})
    result["audio_ms_per_turn"] = round(audio["synth_ms_per_turn"] + audio["analyse_ms_per_turn"], 1)
    result["perception_ms_per_turn"] = round(result["video_ms_per_turn"] + result.get("fovea_ms_per_turn", 0.0)
                                             + result["audio_ms_per_turn"], 1)
    return result


def contact_sheet(path, seed: int = 0, frames: int = 4, scale: int = 1) -> Path:
    """A PNG of what the robot's eyes record: per appearance (rows), ``frames`` interview-shaped
    frames of one window through the camera's flaws, the face view above its gaze fovea, each
    frame at ``scale`` x its pixels. For checking by eye that the frames look like a camera's."""
    import cv2

    from twin.atomic import atomic_write_bytes

    rng = np.random.default_rng([seed, 0x5EE7])
    rig = Rig()
    rows = []
    try:
        for name in (*TRAIN_APPEARANCES, *HELDOUT_APPEARANCES):
            light = HELDOUT_LIGHT if name in HELDOUT_APPEARANCES else TRAIN_LIGHT
            truth = draw_truth(frames, rng, (name,), light, camera=True, interview_share=1.0, window=frames)
            face, eyes = rig.render(truth, rng, fovea=True)
            rows.append(np.concatenate([np.concatenate(list(face), 1), np.concatenate(list(eyes), 1)], 0))
    finally:
        rig.close()
    sheet = np.concatenate(rows, 0)
    if scale > 1:
        sheet = cv2.resize(sheet, (sheet.shape[1] * scale, sheet.shape[0] * scale), interpolation=cv2.INTER_NEAREST)
    ok, png = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("could not encode the contact sheet")
    atomic_write_bytes(path, png.tobytes())
    return Path(path)


def markdown(result: dict) -> str:
    from twin.kappa import CHANNELS

    names = list(result)
    rows = ["| figure | " + " | ".join(n.replace("_", " ") for n in names) + " |",
            "|---|" + "---|" * len(names)]
    keys = ["face_detection_accuracy", *[f"{p}_error_deg" for p in POSE], *[f"{a}_r" for a in AUS]]
    keys += [k for k in ("fovea_gaze_yaw_error_deg", "fovea_gaze_pitch_error_deg", "fovea_gaze_yaw_r",
                         "fovea_gaze_pitch_r", "fixation_error_rms_deg", "look_share") if k in result[names[0]]]
    for key in keys:
        label = key.replace("_error_deg", " error (°)").replace("_r", " r").replace("_", " ")
        rows.append(f"| {label} | " + " | ".join(f"{result[n][key]:.3f}" if "error" not in key
                                                 else f"{result[n][key]:.2f}" for n in names) + " |")
    for channel in CHANNELS:
        for level in ("frame", "window"):
            for key, label in (("kappa_error_spearman", "Spearman ρ(κ, error)"),
                               ("kappa_worst_quartile_auroc", "AUROC of low κ, worst quarter")):
                if level in result[names[0]]["kappa"][channel]:
                    rows.append(f"| κ_{channel} {label}, per {level} | "
                                + " | ".join(f"{result[n]['kappa'][channel][level][key]:.3f}" for n in names) + " |")
    rows.append("")
    rows.append("| appearance | " + " | ".join(f"{a} r" for a in AUS) + " |")
    rows.append("|---|" + "---|" * len(AUS))
    for n in names:
        for a, by in result[n].get("au_r_by_appearance", {}).items():
            rows.append(f"| {a} ({n.replace('_', ' ')}) | " + " | ".join(f"{by[u]:.2f}" for u in AUS) + " |")
    return "\n".join(rows) + "\n"


def main(argv=None) -> int:
    import argparse
    import json

    from twin.atomic import finite_json as finite
    from twin.render import RenderUnavailable, check_gl

    parser = argparse.ArgumentParser(prog="python -m twin.perception", description=__doc__.split("\n")[0])
    parser.add_argument("command", choices=("train", "train-gaze", "calibrate", "evaluate", "measure-camera", "sheet"),
                        help="train / train-gaze: refit the face extractor / gaze reader; calibrate: refit the face "
                             "extractor's κ; evaluate: accuracy and κ on fresh renders; measure-camera: the twin's "
                             "fixation error and eye motion (twin/data/camera_motion.json); sheet: a PNG of the eyes' "
                             "frames per appearance (--out, default perception_views.png)")
    parser.add_argument("--frames", type=int, default=None,
                        help="frames to render (train 8000, train-gaze 6000, calibrate 1600, evaluate 960 per set)")
    parser.add_argument("--epochs", type=int, default=None, help="train 30, train-gaze 20")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="evaluate: print JSON")
    parser.add_argument("--plot", default="kappa_calibration.png",
                        help="evaluate: where the κ calibration plot (PNG) goes (default: kappa_calibration.png)")
    parser.add_argument("--out", default=str(WEIGHTS_PATH),
                        help="train / train-gaze: where the weights go (default: the shipped file)")
    args = parser.parse_args(argv)
    if args.frames is not None and args.frames < 16:
        parser.error("--frames must be at least 16")
    if args.epochs is not None and args.epochs < 1:
        parser.error("--epochs must be at least 1")
    try:
        check_gl()
    except RenderUnavailable as error:
        print(f"perception needs off-screen rendering: {error}")
        return 2
    import torch

    torch.set_num_threads(1)
    if args.command == "train":
        train(args.frames or 8000, args.epochs or 30, args.seed, Path(args.out))
        return 0
    if args.command == "measure-camera":
        from twin.camera import MOTION_PATH, write_measurement

        out = Path(args.out) if args.out != str(WEIGHTS_PATH) else MOTION_PATH
        result = write_measurement(out, seed=args.seed)
        print(f"{len(result['pairs'])} ticks; gaze error RMS {result['gaze_error_deg_rms']}°, "
              f"median {result['gaze_error_deg_median']}°; wrote {out}")
        return 0
    if args.command == "sheet":
        out = Path(args.out) if args.out != str(WEIGHTS_PATH) else Path("perception_views.png")
        print(f"wrote {contact_sheet(out, args.seed)}")
        return 0
    if args.command == "calibrate":
        try:
            extractor = Extractor.load(Path(args.out))
        except ValueError as error:
            print(error)
            return 2
        calibrate_kappa(extractor, args.frames or KAPPA_CALIBRATION_FRAMES, args.seed)
        extractor.save(Path(args.out))
        print(f"wrote {args.out}")
        return 0
    if args.command == "train-gaze":
        out = Path(args.out) if args.out != str(WEIGHTS_PATH) else GAZE_WEIGHTS_PATH
        train_gaze(args.frames or 6000, args.epochs or 20, args.seed, out)
        return 0
    try:
        result = evaluate(None, args.frames or 960, args.seed + 1, args.plot)
    except ValueError as error:
        print(error)
        return 2
    print(json.dumps(finite(result), indent=1) if args.json else markdown(result), end="")
    import sys

    print(f"κ calibration plot: {args.plot}", file=sys.stderr if args.json else sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
