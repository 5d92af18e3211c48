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
FIXATION_SD = 0.004  # rad, how closely the fovea holds the patient's eyes (assumption)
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
TRAIN_LIGHT = (0.7, 1.3)  # scale of every light's diffuse term in fitting
HELDOUT_LIGHT = (0.45, 0.6)  # a dimmer room, outside the fitted range
# A mirrored frame shows the mirrored pose: yaw and roll (head and gaze) change sign.
MIRROR = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0])
# κ = face probability × exp(−max(0, residual − r50) / s): 1 for a frame as self-consistent as the
# median fresh render, half at the 90th percentile (r50 and s measured on fresh renders after
# fitting, stored with the weights; these defaults are for weights without them).
RESIDUAL_MEDIAN, RESIDUAL_SCALE = 0.1, 0.1
WEIGHTS_PATH = Path(__file__).resolve().parent / "data" / "face_extractor.pt"
WEIGHTS_FORMAT = "ameca-sim/face-extractor/1"


@dataclass
class Truth:
    """What a set of frames shows: (n, 6) AU intensities 0..5, (n, 6) pose (``POSE``, rad), (n,)
    face in view, and the appearance and light scale of each frame."""

    aus: np.ndarray
    pose: np.ndarray
    face: np.ndarray
    appearance: list
    light: np.ndarray

    def rows(self, index: slice) -> Truth:
        return Truth(self.aus[index], self.pose[index], self.face[index], self.appearance[index], self.light[index])


INTERVIEW_SHARE = 0.5  # draws shaped like an interview (below), the rest uniform over the ranges
INTERVIEW_AU_MAX = 2.0  # an interviewee's AU intensities are mostly below 2 (assumption)
INTERVIEW_HEAD_SD = 0.12  # rad, head pose about frontal (assumption)
INTERVIEW_AVERT = (0.35, -0.1)  # eye yaw (either side) and pitch of an averted gaze (rad)


def draw_truth(n: int, rng: np.random.Generator, appearances=TRAIN_APPEARANCES, light=TRAIN_LIGHT) -> Truth:
    """``n`` random patient states. A share ``INTERVIEW_SHARE`` is shaped like an interview (AUs
    0..2, the head near frontal, gaze on the robot or averted to one side); the rest is uniform
    over ``POSE_RANGE`` with AUs 0..5. Each AU is off with probability 0.4."""
    interview = rng.random(n) < INTERVIEW_SHARE
    top = np.where(interview, INTERVIEW_AU_MAX, 5.0)[:, None]
    aus = np.where(rng.random((n, len(AUS))) < 0.4, 0.0, rng.random((n, len(AUS))) * top)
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
    names = [appearances[int(i)] for i in rng.integers(len(appearances), size=n)]
    return Truth(aus, pose, face, names, rng.uniform(*light, n))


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
        """(n, FRAME, FRAME, 3) uint8 frames of ``truth``; the robot's gaze jitters by a few
        degrees around the face, or looks 15-30° away where ``truth.face`` is False. With
        ``fovea``, also the gaze fovea's frames (``GAZE_CAMERA``, the same size), fixating the
        patient's eyes within ``FIXATION_SD`` (drawn from ``fovea_rng`` when given, so the face
        frames are those of the same call without the fovea): returns (frames, fovea frames)."""
        import mujoco

        from twin.face import APPEARANCES, apply_appearance, weights_from_aus

        m = self.scene.model
        out = np.empty((len(truth.face), FRAME, FRAME, 3), np.uint8)
        eyes = np.empty_like(out) if fovea else None
        for i in range(len(truth.face)):
            apply_appearance(m, APPEARANCES[truth.appearance[i]])
            m.light_diffuse[:] = self.base_diffuse * truth.light[i]
            m.vis.headlight.diffuse[:] = self.base_headlight * truth.light[i]
            self.face.set_weights(weights_from_aus(dict(zip(AUS, truth.aus[i]))))
            pose = dict(zip(POSE, truth.pose[i]))
            self.face.set_pose(self.scene.data, **pose)
            if truth.face[i]:
                jitter = rng.normal(0.0, 0.025, 2)
            else:
                jitter = rng.choice([-1.0, 1.0], 2) * rng.uniform(0.26, 0.5, 2)
            self._look(*jitter)
            self.scene.forward()
            renderer = self.scene.renderer(FRAME, FRAME)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            out[i] = self.scene.render(CAMERA, FRAME, FRAME)
            if fovea:
                self._fixate(*(fovea_rng or rng).normal(0.0, FIXATION_SD, 2))
                mujoco.mj_kinematics(m, self.scene.data)  # the eye moved; the mesh did not
                mujoco.mj_camlight(m, self.scene.data)
                eyes[i] = self.scene.render(GAZE_CAMERA, FRAME, FRAME)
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
    return x - x.mean(dim=(1, 2, 3), keepdim=True)  # the room's brightness is not a feature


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
        intensities 0..5, ``pose`` (n, 6) in rad (``POSE``), ``residual`` (rad: how far the
        reading of the mirrored frame is from the mirrored reading, the extractor's own
        consistency) and ``reliability`` (the face channel's κ: confidence × exp(−max(0,
        residual − r50) / s), with r50 and s from the fit's calibration renders)."""
        import torch

        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[1:] != (FRAME, FRAME, 3):
            raise ValueError(f"frames must be (n, {FRAME}, {FRAME}, 3), got {frames.shape}")
        with torch.no_grad():
            x = _inputs(frames)
            both = self.net.eval()(torch.cat([x, torch.flip(x, dims=(3,))])).numpy().astype(float)
        y, mirrored = both[:len(frames)], both[len(frames):]
        pose, pose_m = y[:, 1 + len(AUS):], mirrored[:, 1 + len(AUS):] * MIRROR
        residual = np.abs(pose - pose_m).mean(axis=1)
        confidence = 1.0 / (1.0 + np.exp(-y[:, 0]))
        return {"face_confidence": confidence, "aus": np.clip(5.0 * y[:, 1:1 + len(AUS)], 0.0, 5.0), "pose": pose,
                "residual": residual, "reliability": confidence * self.residual_factor(residual)}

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
        import torch.nn.functional as F

        x = np.asarray(frames)  # uint8; each batch is converted on its own (8 000 frames are 0.9 GB as floats)
        face, aus, pose = _targets(truth)

        def batch_loss(idx):
            y = self.net(_inputs(x[idx.numpy()]))
            seen = face[idx]
            loss = F.binary_cross_entropy_with_logits(y[:, 0], seen)
            w = seen[:, None]
            loss = loss + 8.0 * ((y[:, 1:1 + len(AUS)] - aus[idx]).pow(2) * w).sum() / w.sum().clamp(min=1.0)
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


def accuracy(extractor: Extractor, frames: np.ndarray, truth: Truth, gaze: np.ndarray | None = None) -> dict:
    """Head-pose and gaze error (degrees, mean absolute per angle, frames with a face), each AU's
    correlation with the truth, face detection accuracy, and the face confidence's spread; with
    ``gaze`` (the gaze reader's yaw and pitch from the fovea), its error and correlation too."""
    out = extractor(frames)
    seen = truth.face
    err = np.degrees(np.abs(out["pose"][seen] - truth.pose[seen]))
    result = {"frames": int(len(seen)), "frames_with_face": int(seen.sum()),
              "face_detection_accuracy": float(np.mean((out["face_confidence"] > 0.5) == seen))}
    for k, name in enumerate(POSE):
        result[f"{name}_error_deg"] = float(err[:, k].mean())
    for k, name in enumerate(AUS):
        a, b = out["aus"][seen, k], truth.aus[seen, k]
        result[f"{name}_r"] = float(np.corrcoef(a, b)[0, 1]) if a.std() > 0 and b.std() > 0 else 0.0
    kappa = out["reliability"][seen]
    result["kappa_mean"] = float(kappa.mean())
    result["kappa_p10"] = float(np.quantile(kappa, 0.1))
    result["kappa_without_face_mean"] = float(out["reliability"][~seen].mean()) if (~seen).any() else 0.0
    if gaze is not None:
        for k, name in enumerate(("gaze_yaw", "gaze_pitch")):
            result[f"fovea_{name}_error_deg"] = float(np.degrees(np.abs(gaze[:, k] - truth.pose[:, k])).mean())
            result[f"fovea_{name}_r"] = float(np.corrcoef(gaze[:, k], truth.pose[:, k])[0, 1])
    names = np.asarray(truth.appearance)
    result["kappa_by_appearance"] = {str(a): float(out["reliability"][seen & (names == a)].mean())
                                     for a in sorted(set(truth.appearance)) if (seen & (names == a)).any()}
    return result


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
    try:  # κ's calibration on fresh renders of the training appearances
        truth = draw_truth(CALIBRATION_FRAMES, rng)
        extractor.calibrate(rig.render(truth, rng), truth)
    finally:
        rig.close()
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
    losses = reader.fit(eyes, truth.pose[:, :2], epochs, seed,
                        progress=lambda e, loss: log(f"epoch {e}/{epochs}: loss {loss:.5f}") if e % 5 == 0 else None)
    reader.meta = {"frames": n_frames, "epochs": epochs, "seed": seed, "final_loss": round(losses[-1], 6),
                   "train_appearances": list(TRAIN_APPEARANCES), "fit_s": round(time.perf_counter() - start, 1)}
    reader.save(out)
    log(f"fitted in {reader.meta['fit_s']} s; wrote {out}")
    return reader


def evaluate(extractor: Extractor | None = None, n_frames: int = 600, seed: int = 1) -> dict:
    """Accuracy on fresh renders: the training appearances under the training lighting, the
    held-out appearances under it, and the training appearances in a dimmer room."""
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
            truth = draw_truth(n_frames, rng, appearances, light)
            if reader is None:
                result[name] = accuracy(extractor, rig.render(truth, rng), truth)
            else:
                frames, eyes = rig.render(truth, rng, fovea=True, fovea_rng=np.random.default_rng([seed, 0xF0, k]))
                result[name] = accuracy(extractor, frames, truth, reader(eyes))
    finally:
        rig.close()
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
        rig.render(draw_truth(2, rng), rng)  # the GL context and buffers exist before timing
        start = time.perf_counter()
        images = rig.render(truth, rng)
        render_s = (time.perf_counter() - start) / frames
        start = time.perf_counter()
        _, eyes = rig.render(truth, rng, fovea=True)
        fovea_s = (time.perf_counter() - start) / frames - render_s  # the fovea's own render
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


def markdown(result: dict) -> str:
    names = list(result)
    rows = ["| figure | " + " | ".join(n.replace("_", " ") for n in names) + " |",
            "|---|" + "---|" * len(names)]
    keys = ["face_detection_accuracy", *[f"{p}_error_deg" for p in POSE], *[f"{a}_r" for a in AUS],
            "kappa_mean", "kappa_p10", "kappa_without_face_mean"]
    keys += [k for k in ("fovea_gaze_yaw_error_deg", "fovea_gaze_pitch_error_deg", "fovea_gaze_yaw_r",
                         "fovea_gaze_pitch_r") if k in result[names[0]]]
    for key in keys:
        label = key.replace("_error_deg", " error (°)").replace("_r", " r").replace("_", " ")
        rows.append(f"| {label} | " + " | ".join(f"{result[n][key]:.3f}" if "error" not in key
                                                 else f"{result[n][key]:.1f}" for n in names) + " |")
    rows.append("")
    for n in names:
        by = result[n].get("kappa_by_appearance", {})
        rows.append(f"κ by appearance, {n.replace('_', ' ')}: " + ", ".join(f"{a} {v:.2f}" for a, v in by.items()))
    return "\n".join(rows) + "\n"


def main(argv=None) -> int:
    import argparse
    import json

    from twin.render import RenderUnavailable, check_gl

    parser = argparse.ArgumentParser(prog="python -m twin.perception", description=__doc__.split("\n")[0])
    parser.add_argument("command", choices=("train", "train-gaze", "evaluate"))
    parser.add_argument("--frames", type=int, default=None, help="frames to render (train 8000, evaluate 600 per set)")
    parser.add_argument("--epochs", type=int, default=None, help="train 30, train-gaze 20")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="evaluate: print JSON")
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
    if args.command == "train-gaze":
        out = Path(args.out) if args.out != str(WEIGHTS_PATH) else GAZE_WEIGHTS_PATH
        train_gaze(args.frames or 6000, args.epochs or 20, args.seed, out)
        return 0
    result = evaluate(None, args.frames or 600, args.seed + 1)
    print(json.dumps(result, indent=1) if args.json else markdown(result), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
