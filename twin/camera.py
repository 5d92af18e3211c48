"""The robot's eye camera and its flaws: what a real camera in a moving eye does to a frame.

Every flaw is an assumption of this module, its parameters stated beside it (``CameraFlaws``):

* **fixation error and motion** come from the twin itself, not an assumed constant:
  ``measure`` runs the twin's listening script (gaze held on the patient with glances away,
  nods and idle motion), and records, at every control tick while the gaze target is the
  patient, the eye's gaze error (deg) and the eye camera's angular speed (deg/s). The pairs are
  shipped in ``twin/data/camera_motion.json`` (``python -m twin.perception measure-camera``)
  and drawn jointly, so a frame caught mid-saccade is both off target and blurred;
* **motion blur**: a line kernel along a random direction, ``speed × EXPOSURE_S`` long, in
  pixels of the frame;
* **exposure**: auto-exposure that is off by a per-window error of ``EXPOSURE_SD_STOPS``
  (log2), applied as a gain, clipped at the sensor's full scale;
* **sensor noise**: shot noise (variance ∝ signal, ``SHOT_NOISE``) and read noise
  (``READ_NOISE_DN``), both amplified by the gain a dim room needs;
* **compression**: JPEG at a per-window quality drawn from ``JPEG_QUALITY`` (a video stream's
  intra frames).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MOTION_PATH = Path(__file__).resolve().parent / "data" / "camera_motion.json"
MOTION_FORMAT = "ameca-sim/camera-motion/1"
FIELD_OF_VIEW_DEG = 20.0  # the face camera's (models/scene.xml eye_fovea)
EXPOSURE_S = 1.0 / 60.0  # shutter time of an indoor video camera at 30 fps (assumption)
EXPOSURE_SD_STOPS = 0.35  # auto-exposure error per window, log2 (assumption)
SHOT_NOISE = 0.08  # shot-noise variance per DN of signal at unit gain: SD 3.5 DN at mid-grey (assumption)
READ_NOISE_DN = 1.0  # read-noise SD at unit gain, DN (assumption)
JPEG_QUALITY = (35, 90)  # per-window JPEG quality range (assumption)
MEASURE_SECONDS = 60.0
MEASURE_EVERY_TICKS = 5  # keep every 5th control tick (20 Hz): 1 200 pairs a minute


@dataclass(frozen=True)
class Window:
    """One frame's (or window's) camera state: exposure error (stops), JPEG quality, and the gain
    the room's light needs (1 at the rig's nominal light)."""

    exposure_stops: float
    jpeg_quality: int
    gain: float


@dataclass(frozen=True)
class CameraFlaws:
    """The flaws' parameters (defaults: the module's assumptions); ``CameraFlaws.none()`` is a
    perfect camera."""

    exposure_s: float = EXPOSURE_S
    exposure_sd_stops: float = EXPOSURE_SD_STOPS
    shot_noise: float = SHOT_NOISE
    read_noise_dn: float = READ_NOISE_DN
    jpeg_quality: tuple[int, int] = JPEG_QUALITY
    enabled: bool = True

    @classmethod
    def none(cls) -> CameraFlaws:
        return cls(enabled=False)

    @staticmethod
    def state(exposure_stops: float, jpeg_quality: float, light: float) -> Window:
        gain = 1.0 / max(float(light), 0.05)  # auto-exposure brings a dim room up to level
        return Window(float(exposure_stops), int(round(jpeg_quality)), gain)

    def blur_px(self, speed_deg_s: float, frame_px: int, fov_deg: float = FIELD_OF_VIEW_DEG) -> float:
        return float(speed_deg_s) * self.exposure_s * frame_px / fov_deg

    def apply(self, frame: np.ndarray, window: Window, speed_deg_s: float, rng: np.random.Generator,
              fov_deg: float = FIELD_OF_VIEW_DEG) -> np.ndarray:
        """The frame as this camera records it. The renderer lit it at the room's light; the
        camera's gain (``window.gain``) undoes the dimness and amplifies the noise, its exposure
        error does not. Blur: the eye's angular speed over the shutter time, in this view's
        pixels (``fov_deg``: 20° face view, 6° gaze fovea)."""
        import cv2

        if not self.enabled:
            return frame
        x = frame.astype(np.float32)
        length = min(self.blur_px(speed_deg_s, frame.shape[0], fov_deg), float(frame.shape[0]))
        if length >= 1.0:
            x = cv2.filter2D(x, -1, line_kernel(length, float(rng.uniform(0.0, math.pi))),
                             borderType=cv2.BORDER_REPLICATE)
        scene_gain = window.gain * 2.0 ** window.exposure_stops
        signal = np.clip(x, 0.0, None)
        # noise is added to the signal as captured (before the gain), then amplified with it
        sd = np.sqrt(self.shot_noise * signal / window.gain + self.read_noise_dn ** 2)
        x = (signal / window.gain + sd * rng.standard_normal(x.shape).astype(np.float32)) * scene_gain
        out = np.clip(np.rint(x), 0, 255).astype(np.uint8)
        ok, data = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, window.jpeg_quality])
        return cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if ok else out


def line_kernel(length: float, angle: float) -> np.ndarray:
    """A normalised motion-blur kernel: a line ``length`` px long at ``angle`` (rad)."""
    size = int(math.ceil(length)) | 1
    k = np.zeros((size, size), np.float32)
    c = size // 2
    for s in np.linspace(-0.5 * (length - 1), 0.5 * (length - 1), max(2 * size, 3)):
        x, y = c + s * math.cos(angle), c + s * math.sin(angle)
        k[int(round(y)), int(round(x))] += 1.0
    return k / k.sum()


# --- the twin's own fixation error and eye motion -------------------------------------------------

def measure(seconds: float = MEASURE_SECONDS, seed: int = 0) -> dict:
    """Runs the twin's listening script for ``seconds`` and returns the (gaze error deg, eye
    camera speed deg/s) pairs of the ticks whose gaze target is the patient."""
    import mujoco

    from twin import behaviours as bh
    from twin.runtime import Twin

    twin = Twin.create(seed=seed)
    script = bh.load_script("listening")
    patient = np.asarray(next(c.point for c in script.commands if isinstance(c, bh.GazeAt)), float)
    twin.schedule_script(script)
    cam = mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_CAMERA, "eye_fovea")
    if cam < 0:
        raise ValueError("the twin's model has no eye_fovea camera")
    previous, pairs, tick = None, [], 0
    while twin.time < seconds:
        twin.step()
        tick += 1
        rot = twin.data.cam_xmat[cam].reshape(3, 3).copy()
        if previous is not None and tick % MEASURE_EVERY_TICKS == 0 and twin.gaze_target is not None \
                and np.allclose(twin.gaze_target, patient):
            cos = (np.trace(rot @ previous.T) - 1.0) / 2.0
            speed = math.degrees(math.acos(min(1.0, max(-1.0, cos)))) / twin.dt_tick
            pairs.append((round(twin.gaze_error_deg(), 4), round(speed, 3)))
        previous = rot
    if not pairs:
        raise ValueError("the listening script never held its gaze on the patient")
    error = np.array([p[0] for p in pairs])
    return {"format": MOTION_FORMAT, "source": f"twin listening script, {seconds:g} s, seed {seed}",
            "command": "python -m twin.perception measure-camera", "every_ticks": MEASURE_EVERY_TICKS,
            "gaze_error_deg_rms": round(float(np.sqrt(np.mean(error ** 2))), 4),
            "gaze_error_deg_median": round(float(np.median(error)), 4), "pairs": pairs}


def write_measurement(path: Path = MOTION_PATH, seconds: float = MEASURE_SECONDS, seed: int = 0) -> dict:
    from twin.atomic import atomic_write_text

    result = measure(seconds, seed)
    atomic_write_text(path, json.dumps(result, separators=(",", ":")) + "\n")
    return result


class Motion:
    """The measured (fixation error, camera speed) pairs, drawn jointly (``draw``)."""

    def __init__(self, path: Path = MOTION_PATH):
        from twin.atomic import read_format_json

        data = read_format_json(path, MOTION_FORMAT, "camera-motion measurement",
                                "python -m twin.perception measure-camera")
        try:
            pairs = np.asarray(data["pairs"], float)
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{path}: field pairs must be a list of [error, speed] pairs") from None
        if pairs.ndim != 2 or pairs.shape[1] != 2 or len(pairs) < 10 or not np.all(np.isfinite(pairs)) \
                or pairs.min() < 0 or pairs[:, 0].max() > 90.0 or pairs[:, 1].max() > 3600.0:
            raise ValueError(f"{path}: field pairs must be at least 10 finite [error deg 0..90, speed deg/s 0..3600] pairs")
        self.pairs = pairs
        self.meta = {k: v for k, v in data.items() if k != "pairs"}

    @property
    def fixation_rms_deg(self) -> float:
        return float(np.sqrt(np.mean(self.pairs[:, 0] ** 2)))

    def draw(self, rng: np.random.Generator, n: int, consecutive: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """``n`` frames' fixation offsets (n, 2; rad, yaw and pitch: the measured error in a random
        direction) and camera speeds (n,; deg/s). ``consecutive``: a run of measured ticks spaced
        like the window's frames (0.25 s), so a window shares its motion episode."""
        if consecutive:
            step = max(1, round(0.25 / (MEASURE_EVERY_TICKS * 0.01)))
            start = int(rng.integers(len(self.pairs)))
            idx = (start + step * np.arange(n)) % len(self.pairs)
        else:
            idx = rng.integers(len(self.pairs), size=n)
        error, speed = self.pairs[idx, 0], self.pairs[idx, 1]
        angle = rng.uniform(0.0, 2.0 * math.pi, n)
        offset = np.radians(error)[:, None] * np.stack([np.cos(angle), np.sin(angle)], 1)
        return offset, speed
