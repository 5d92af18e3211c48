"""Renderer conditions: what the robot perceives of the patient's face and head.

Every observation of the batched interview (``control.interview.batched``) reads its face and
pose features from a window of ``WINDOW`` frame states (``frame_states``: the patient's
behaviour at that moment). Condition **A** is a perfect reader of those states
(``perceive_perfectly``). A ``Perceiver`` set on the core (``core.perceive``) reads the same
states otherwise:

* **B-perfect**: the same perfect reader through this hook (equal to A: one definition);
* **B**: each frame rendered from the robot's left eye (``twin.perception.Rig``) on one of the
  extractor's training appearances, under the training lights, and read by the face extractor
  (``twin.perception.Extractor``);
* **B′** (``"B'"``): the same on appearances never used in fitting, in a dimmer room;
* **B-noise**, **B′-noise**: the per-frame readings drawn from the perception-error model
  (``PerceptionNoise``, fitted to B / B′ renders by ``python -m control.experiments.fit_perception``)
  instead of rendered: renderer-B-like noise at training speed.

What a frame shows (each an assumption of this module, stated beside its constant): the AU12 /
AU04 intensities of the face window's samples, the jaw moving with speech and an occasional
blink; the head on a random walk whose per-axis speeds are the pose window's; the patient
looking away in one episode per window whose length keeps the patient's gaze-aversion share
(moved by rapport and by the response to the robot's immediacy) on average, as a combined
eye-head turn; the robot's eye on the patient's face on a share of frames that grows with the
immediacy it offers, off it otherwise (no face).

What the robot gets from the readings: affect = mean(AU12 − AU04) over frames with a face; gaze
aversion = the share of those frames judged averted (a perfect reader knows; otherwise a logistic
read-out of head yaw / pitch about the window's median and eye-in-head yaw and pitch read from
the right eye's gaze fovea, fitted to B renders); head-motion energy = the mean squared
frame-to-frame head speed between frames judged in the same gaze state (an aversion's head turn
counts as gaze, not head motion); the face and pose windows from the same readings; κ_face =
the mean of the per-frame reliability (for a perfect reader the share of frames with the face
in view), κ_pose = the share of frame pairs usable for head motion. AU intensities are the
window's samples clipped at 0 (an intensity cannot be negative). A window without any face found
counts as a dropped face and pose channel. How the gaze share follows the robot's immediacy is
read from these features by the history (``batched.InterviewCore._history``), the same in every
condition. The rapport proxy stays synthesised (no extractor reads rapport), and the audio
channel is untouched here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from control.interview import problem as pr
from control.interview.spaces import AU_MAX, HEAD_SPEED_MAX_RAD_S, WINDOW

CONDITIONS = ("A", "B-perfect", "B", "B'", "B-noise", "B'-noise")
RENDERED = {"B": "train", "B'": "heldout"}
NOISE_PATH = Path(__file__).with_name("data") / "perception_noise.json"
NOISE_FORMAT = "ameca-sim/perception-noise/1"
STREAM = 0xFACE5  # entropy beside a sub-environment's seed for the frames' own draws
FRAME_DT_S = 0.25  # spacing of the window's frames (4 Hz; assumption)
LOOK_SHARE_AT_LOWEST = 0.6  # the robot's eye on the face at the lowest immediacy offered (assumption)
# Gaze aversion as a combined eye-head turn: for a 30° gaze shift the head takes about a third
# (Freedman & Sparks 1997; the split is an assumption), with the eyes and head a little down.
AVERT_EYE_YAW, AVERT_EYE_PITCH = 0.35, -0.10
AVERT_HEAD_YAW, AVERT_HEAD_PITCH = 0.18, -0.08
SPEECH_JAW_MAX = 1.5  # AU26 while talking, uniform 0..this (assumption)
BLINK_SHARE, BLINK_AU45 = 0.1, 4.0  # frames caught mid-blink (assumption)
HEAD_OFFSET_SD = 0.08  # rad, a patient's resting head pose about frontal (assumption)
FOUND = 0.5  # face-found threshold on the extractor's probability
N_AVERT_FEATURES = 4  # avert_features


def _rng(seed: int, episode: int, t: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(episode), int(t), STREAM])


# Per frame, the uniforms a window's states are drawn from (``FRAME_DRAWS`` per frame; the last three
# columns of a window's first frame are the window's own draws).
F_LOOK, F_JAW, F_BLINK = 0, 1, 2
F_STEP = slice(3, 6)
F_EYE = slice(6, 8)
F_ROUND, F_START, F_SIDE = 8, 9, 10
FRAME_DRAWS = 11


def patient_pose(patient_index: int) -> tuple[np.ndarray, float]:
    """A patient's resting head pose about frontal (yaw, pitch, roll; rad) and shoulder posture,
    the same in every window and condition."""
    from twin.perception import POSE_RANGE

    g = np.random.default_rng([int(patient_index), STREAM])
    lo = np.array([POSE_RANGE[k][0] for k in ("head_yaw", "head_pitch", "head_roll")])
    hi = np.array([POSE_RANGE[k][1] for k in ("head_yaw", "head_pitch", "head_roll")])
    return np.clip(g.normal(0.0, HEAD_OFFSET_SD, 3), 0.5 * lo, 0.5 * hi), float(g.uniform(0.0, 0.2))


def frame_states(truth: dict) -> dict:
    """Per row and frame, what the frame shows (``twin.perception`` order), vectorised: ``aus``
    (n, W, 6), ``pose`` (n, W, 6: gaze yaw / pitch, head yaw / pitch / roll, posture), ``look``
    (n, W) bool (the robot's eye on the face), ``averted`` (n, W) bool.

    ``truth``: the window's AU12 / AU04 samples (n, W), the aversion ``share`` (n,), head
    ``speed`` (n, W, 3), the immediacy ``offered`` (n,), the patient's resting ``rest`` (n, 3) and
    ``posture`` (n,), and the frame uniforms ``frame_u`` (n, W, FRAME_DRAWS). The patient looks
    away in one episode per window lasting round(share · W) frames (randomly rounded, so the
    share is kept on average) starting at a random frame."""
    from scipy.special import ndtri

    from twin.perception import AUS, POSE_RANGE

    u = np.asarray(truth["frame_u"], float)
    n = u.shape[0]
    frames = np.arange(WINDOW)[None, :]
    aus = np.zeros((n, WINDOW, len(AUS)))
    aus[:, :, AUS.index("AU12")] = np.clip(truth["au12"], 0.0, AU_MAX)
    aus[:, :, AUS.index("AU04")] = np.clip(truth["au04"], 0.0, AU_MAX)
    aus[:, :, AUS.index("AU26")] = SPEECH_JAW_MAX * u[:, :, F_JAW]
    aus[:, :, AUS.index("AU45")] = np.where(u[:, :, F_BLINK] < BLINK_SHARE, BLINK_AU45, 0.0)
    lo = np.array([POSE_RANGE[k][0] for k in ("head_yaw", "head_pitch", "head_roll")])
    hi = np.array([POSE_RANGE[k][1] for k in ("head_yaw", "head_pitch", "head_roll")])
    share_look = LOOK_SHARE_AT_LOWEST + (1.0 - LOOK_SHARE_AT_LOWEST) * np.clip(truth["offered"], 0.0, 1.0)
    look = u[:, :, F_LOOK] < share_look[:, None]
    count = np.clip(np.floor(np.clip(truth["share"], 0.0, 1.0) * WINDOW + u[:, 0, F_ROUND]), 0, WINDOW)
    start = np.floor(u[:, 0, F_START] * (WINDOW - count + 1))
    averted = (frames >= start[:, None]) & (frames < (start + count)[:, None])
    side = np.where(u[:, 0, F_SIDE] < 0.5, -1.0, 1.0)[:, None]
    steps = truth["speed"] * FRAME_DT_S * np.where(u[:, :, F_STEP] < 0.5, -1.0, 1.0)
    head = truth["rest"][:, None, :] + np.cumsum(steps, axis=1) - steps[:, :1]
    turn = np.stack([side * AVERT_HEAD_YAW, np.full_like(side, AVERT_HEAD_PITCH), np.zeros_like(side)], axis=2)
    head_seen = head + np.where(averted[:, :, None], turn, 0.0)
    eye = 0.03 * ndtri(np.clip(u[:, :, F_EYE], 1e-9, 1.0 - 1e-9))  # fixational jitter, rad
    pose = np.zeros((n, WINDOW, 6))
    pose[:, :, 2:5] = np.clip(head_seen, lo, hi)
    pose[:, :, 0] = np.where(averted, side * AVERT_EYE_YAW, eye[:, :, 0])
    pose[:, :, 1] = np.where(averted, AVERT_EYE_PITCH, eye[:, :, 1])
    pose[:, :, 5] = np.asarray(truth["posture"], float)[:, None]
    return {"aus": aus, "pose": pose, "look": look, "averted": averted}


# --- what the robot makes of a window's readings ---------------------------------------------------

def avert_features(head: np.ndarray, gaze: np.ndarray, found: np.ndarray) -> np.ndarray:
    """(n, W, 4): |head yaw − the window's median|, head pitch below its median (medians over
    the frames with a face), |eye-in-head yaw| and eye-in-head pitch (``gaze``: (n, W, 2))."""
    masked = np.where(found[:, :, None], head, np.nan)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            med = np.nanmedian(masked, axis=1, keepdims=True)
    med = np.where(np.isnan(med), 0.0, med)
    return np.stack([np.abs(head[:, :, 0] - med[:, :, 0]), med[:, :, 1] - head[:, :, 1], np.abs(gaze[:, :, 0]),
                     gaze[:, :, 1]], axis=2)


def avert_probability(features: np.ndarray, coef) -> np.ndarray:
    c = np.asarray(coef, float)
    return 1.0 / (1.0 + np.exp(-(c[0] + features @ c[1:])))


def fit_avert(features: np.ndarray, averted: np.ndarray, iterations: int = 50) -> list[float]:
    """Logistic regression by Newton's method (a bias and one coefficient per feature)."""
    x = np.concatenate([np.ones((len(features), 1)), features], 1)
    y = averted.astype(float)
    w = np.zeros(x.shape[1])
    for _ in range(iterations):
        p = 1.0 / (1.0 + np.exp(-x @ w))
        h = x.T @ (x * (p * (1 - p))[:, None]) + 1e-3 * np.eye(x.shape[1])
        step = np.linalg.solve(h, x.T @ (y - p) - 1e-3 * w)
        w += step
        if np.abs(step).max() < 1e-8:
            break
    return w.tolist()


def aggregate(readings: dict, coef) -> dict:
    """The face and pose features of each row's window from its per-frame readings
    (``face_confidence``, ``reliability``, ``aus``, ``pose``; (n, W[, k]))."""
    from twin.perception import AUS

    conf, reliab = readings["face_confidence"], readings["reliability"]
    found = conf > FOUND
    n_found = found.sum(1)
    any_face = n_found > 0
    au12, au04 = readings["aus"][:, :, AUS.index("AU12")], readings["aus"][:, :, AUS.index("AU04")]
    head = readings["pose"][:, :, 2:5]
    if "averted" in readings:  # a perfect reader knows which frames are averted
        p_avert = readings["averted"].astype(float)
    else:
        p_avert = avert_probability(avert_features(head, readings["pose"][:, :, 0:2], found), coef)

    def found_mean(v):
        return np.where(any_face, (v * found).sum(1) / np.maximum(n_found, 1), 0.0)

    affect, share = found_mean(au12 - au04), found_mean(p_avert)
    # head motion between frames of one gaze state: an aversion's head turn is counted as gaze
    averted = p_avert > 0.5
    pairs = found[:, 1:] & found[:, :-1] & (averted[:, 1:] == averted[:, :-1])
    speed = np.abs(np.diff(head, axis=1)) / FRAME_DT_S  # (n, W-1, 3)
    n_pairs = pairs.sum(1)
    energy = np.where(n_pairs > 0, ((speed ** 2).sum(2) * pairs).sum(1) / np.maximum(n_pairs, 1), np.nan)
    mean_speed = np.where(n_pairs[:, None] > 0, (speed * pairs[:, :, None]).sum(1) / np.maximum(n_pairs, 1)[:, None], 0.0)
    speed_k = np.concatenate([speed[:, :1], speed], 1)  # the first frame takes its successor's speed
    pair_k = np.concatenate([pairs[:, :1], pairs], 1)
    pose_window = np.where(pair_k[:, :, None], speed_k, mean_speed[:, None, :]) / HEAD_SPEED_MAX_RAD_S
    fill = np.stack([found_mean(au12), found_mean(au04), share], 1)[:, None, :]
    face_window = np.where(found[:, :, None], np.stack([au12, au04, p_avert], 2), fill)
    face_window = face_window / np.array([AU_MAX, AU_MAX, 1.0])
    return {"affect": affect, "share": share, "energy": energy, "face": face_window, "pose": pose_window,
            "kappa_face": reliab.mean(1), "kappa_pose": pairs.mean(1), "face_found": any_face,
            "pose_found": n_pairs > 0, "frames_found": found.mean(1)}


# --- the per-frame readings: perfect, rendered, or drawn from the error model ----------------------

class PerfectReadings:
    """A perfect reader of the frame states: a face on exactly the frames the robot's eye is on
    it, every AU, angle and aversion as it is (condition A, and B-perfect)."""

    needs_rng = False

    def __call__(self, states: dict, patients: np.ndarray, rngs) -> dict:
        look = states["look"].astype(float)
        return {"face_confidence": look, "reliability": look, "aus": states["aus"].copy(),
                "pose": states["pose"].copy(), "averted": states["averted"] & states["look"]}



class RenderedReadings:
    """Frames rendered from the robot's eyes (the face view and the gaze fovea), read by the face
    extractor and the gaze reader."""

    def __init__(self, appearances: str = "train"):
        from twin.perception import (
            HELDOUT_APPEARANCES,
            HELDOUT_LIGHT,
            TRAIN_APPEARANCES,
            TRAIN_LIGHT,
            Extractor,
            GazeReader,
            Rig,
        )

        self.appearances = TRAIN_APPEARANCES if appearances == "train" else HELDOUT_APPEARANCES
        self.light = TRAIN_LIGHT if appearances == "train" else HELDOUT_LIGHT
        self.rig = Rig()
        self.extractor = Extractor.load()
        self.gaze = GazeReader.load()
        self.frames = 0

    def __call__(self, states: dict, patients: np.ndarray, rngs: list[np.random.Generator]) -> dict:
        from twin.perception import Truth

        n = len(patients)
        names = [self.appearances[int(p) % len(self.appearances)] for p in patients for _ in range(WINDOW)]
        light = np.repeat([g.uniform(*self.light) for g in rngs], WINDOW)
        truth = Truth(states["aus"].reshape(n * WINDOW, -1), states["pose"].reshape(n * WINDOW, -1),
                      states["look"].reshape(-1), names, light)
        if n == 0:
            return {"face_confidence": np.zeros((0, WINDOW)), "reliability": np.zeros((0, WINDOW)),
                    "aus": np.zeros((0, WINDOW, 6)), "pose": np.zeros((0, WINDOW, 6))}
        rendered = [self.rig.render(truth.rows(slice(i * WINDOW, (i + 1) * WINDOW)), g, fovea=True)
                    for i, g in enumerate(rngs)]
        frames = np.concatenate([f for f, _ in rendered])
        eyes = np.concatenate([e for _, e in rendered])
        self.frames += len(frames)
        out = self.extractor(frames)
        out["pose"][:, 0:2] = self.gaze(eyes)  # eye-in-head gaze from the fovea
        return {k: np.asarray(out[k]).reshape((n, WINDOW) + np.shape(out[k])[1:])
                for k in ("face_confidence", "reliability", "aus", "pose")}

    def close(self) -> None:
        self.rig.close()


def _channel_at(name: str) -> tuple[str, int]:
    """Where a channel sits in frame states and readings: ("aus", AU column) or ("pose", column)."""
    from twin.perception import AUS, POSE

    return ("aus", AUS.index(name)) if name in AUS else ("pose", POSE.index(name))


class PerceptionNoise:
    """The perception-error model: per-frame readings drawn given the truth, fitted to rendered
    windows (``fit``). Per channel: reading = a + b · truth + the patient's appearance's constant
    error + a window-constant error + a per-frame error (normal, their SDs fitted); the face
    probability and the reliability are drawn from their empirical quantiles, given whether the
    robot's eye is on the face, with one uniform for both (the errors themselves do not depend
    on them: the model's κ carries no information about a frame's error)."""

    CHANNELS = ("AU12", "AU04", "gaze_yaw", "gaze_pitch", "head_yaw", "head_pitch", "head_roll")

    def __init__(self, model: dict):
        self.model = model

    @staticmethod
    def channels(arrays: dict) -> dict[str, np.ndarray]:
        """Each of ``CHANNELS`` as an (n, W) view of frame states or readings."""
        return {name: arrays[kind][:, :, column] for name in PerceptionNoise.CHANNELS
                for kind, column in [_channel_at(name)]}

    @staticmethod
    def fit(states: dict, readings: dict, appearances: int) -> dict:
        """Per channel, on frames with a face: reading = a + b · truth by least squares, then the
        residual split into a constant per appearance (``appearances`` of them, patient p shown
        as appearance p mod ``appearances``), a per-window part and a per-frame part (method of
        moments, unbiased for the windows' sizes)."""
        look = states["look"]
        look_of = np.asarray(states["patient"]) % appearances
        truth, read = PerceptionNoise.channels(states), PerceptionNoise.channels(readings)
        found = (readings["face_confidence"] > FOUND) & look
        m = found.sum(1)
        windows = m >= 2
        if windows.sum() < 2:
            raise ValueError("too few windows with two or more faces to fit the perception-error model")
        channels = {}
        for name in PerceptionNoise.CHANNELS:
            x, y = truth[name][found], read[name][found]
            b, a = np.polyfit(x, y, 1) if np.ptp(x) > 0 else (0.0, float(np.mean(y)))
            resid = read[name] - (a + b * truth[name])
            bias = [float(resid[found & (look_of[:, None] == k)].mean()) if (found & (look_of[:, None] == k)).any()
                    else 0.0 for k in range(appearances)]
            resid = resid - np.asarray(bias)[look_of][:, None]
            r, f, mw = resid[windows], found[windows], m[windows]
            mean_w = (r * f).sum(1) / mw
            within2 = float((((r - mean_w[:, None]) ** 2) * f).sum() / (mw - 1).sum())
            between2 = max(float(np.var(mean_w)) - within2 * float(np.mean(1.0 / mw)), 0.0)
            channels[name] = {"a": float(a), "b": float(b), "sd_window": float(np.sqrt(between2)),
                              "sd_frame": float(np.sqrt(within2)), "bias_by_appearance": bias,
                              "r": float(np.corrcoef(x, y)[0, 1]) if np.ptp(x) > 0 and np.ptp(y) > 0 else 0.0}
        q = np.linspace(0.0, 1.0, 21)
        quantiles = {}
        for key in ("face_confidence", "reliability"):
            for seen, label in ((True, "look"), (False, "away")):
                v = readings[key][look == seen]
                quantiles[f"{key}_{label}"] = np.quantile(v, q).tolist() if v.size else [0.0] * len(q)
        return {"format": NOISE_FORMAT, "channels": channels, "quantiles": quantiles, "appearances": appearances,
                "frames": int(look.size), "frames_with_face": int(found.sum())}

    def __call__(self, states: dict, patients: np.ndarray, rngs: list[np.random.Generator]) -> dict:
        from twin.perception import AUS

        n = len(patients)
        q = np.linspace(0.0, 1.0, 21)
        conf = np.zeros((n, WINDOW))
        reliab = np.zeros((n, WINDOW))
        aus = np.zeros((n, WINDOW, len(AUS)))
        pose = states["pose"].copy()
        truth = self.channels(states)
        read = {"aus": aus, "pose": pose}
        n_look = int(self.model.get("appearances", 1))
        for i, g in enumerate(rngs):
            u = g.random(WINDOW)  # one uniform for both: a confident frame is a reliable one (comonotone)
            look = states["look"][i]
            for key, out in (("face_confidence", conf), ("reliability", reliab)):
                out[i] = np.where(look, np.interp(u, q, self.model["quantiles"][f"{key}_look"]),
                                  np.interp(u, q, self.model["quantiles"][f"{key}_away"]))
            for name in self.CHANNELS:
                c = self.model["channels"][name]
                bias = c.get("bias_by_appearance", [0.0])[int(patients[i]) % n_look]
                value = c["a"] + c["b"] * truth[name][i] + bias + c["sd_window"] * g.standard_normal() \
                    + c["sd_frame"] * g.standard_normal(WINDOW)
                array, column = _channel_at(name)
                read[array][i, :, column] = value
        aus = np.clip(aus, 0.0, AU_MAX)
        return {"face_confidence": conf, "reliability": reliab, "aus": aus, "pose": pose}


def _read_model(path: Path) -> dict:
    return pr.read_fitted(path, NOISE_FORMAT, "perception-error model", "python -m control.experiments.fit_perception")


def load_noise(condition: str, path: Path = NOISE_PATH) -> PerceptionNoise:
    data = _read_model(path)
    try:
        model = data["conditions"][condition]
        _ = [model["channels"][c]["sd_frame"] for c in PerceptionNoise.CHANNELS], model["quantiles"]
    except (KeyError, TypeError):
        raise ValueError(f"{path}: field conditions.{condition} is missing or incomplete") from None
    return PerceptionNoise(model)


def load_avert(path: Path = NOISE_PATH) -> list[float]:
    coef = _read_model(path).get("avert")
    if not (isinstance(coef, list) and len(coef) == 1 + N_AVERT_FEATURES and all(np.isfinite(coef))):
        raise ValueError(f"{path}: field avert must be {1 + N_AVERT_FEATURES} finite numbers")
    return [float(c) for c in coef]


class Perceiver:
    """The hook ``InterviewCore.perceive``: the face and pose features of each observation, from
    ``readings`` (``PerfectReadings``, ``RenderedReadings`` or ``PerceptionNoise``). Only each
    sub-environment's first episode is perceived (later ones keep condition A's features:
    evaluation plays first episodes), unless ``first_only`` is False. ``record`` keeps every window's states and
    readings (for fitting the error model)."""

    def __init__(self, readings, avert_coef, first_only: bool = True, record: bool = False):
        self.readings = readings
        self.coef = None if avert_coef is None else list(avert_coef)
        self.first_only = bool(first_only)
        self.records: list[tuple[dict, dict]] | None = [] if record else None

    def __call__(self, core, rows: np.ndarray, truth: dict) -> dict | None:
        if self.first_only:
            keep = core.episodes[rows] == 1
        else:
            keep = np.ones(len(rows), bool)
        if not keep.any():
            return None
        sel = rows[keep]
        part = {k: v[keep] for k, v in truth.items()}
        states = frame_states(part)
        rngs = None
        if getattr(self.readings, "needs_rng", True):
            rngs = [_rng(core.seeds[i], core.episodes[i], ti) for i, ti in zip(sel, core.t[sel])]
        readings = self.readings(states, core.patient[sel], rngs)
        if self.records is not None:
            self.records.append(({**states, "patient": core.patient[sel].copy(), "row": sel.copy()}, readings))
        out = aggregate(readings, self.coef)
        out["keep"] = keep
        return out


def perceive_perfectly(truth: dict) -> dict:
    """Condition A: the window's features as a perfect reader of its frame states finds them (the
    same functions as every other condition, so A and B-perfect are one definition)."""
    return aggregate(PerfectReadings()(frame_states(truth), None, None), None)


def features_from(out: dict) -> dict:
    """The vector features the perceived window gives (``spaces.FEATURE_NAMES`` 3, 4, 5)."""
    head = np.where(np.isnan(out["energy"]), 1e-6, np.maximum(out["energy"], 1e-6))
    return {3: pr.to_unit(out["affect"], *pr.AFFECT_RANGE), 4: pr.to_unit(out["share"], 0.0, 1.0),
            5: pr.to_unit(np.log10(head), *pr.LOG10_HEAD_RANGE)}


def perceiver(condition: str, first_only: bool = True, record: bool = False, noise_path: Path = NOISE_PATH,
              avert_coef=None):
    """The ``Perceiver`` of a renderer condition (``CONDITIONS``; None for "A"); the aversion
    read-out from ``noise_path`` unless ``avert_coef`` is given (fitting it)."""
    if condition not in CONDITIONS:
        raise ValueError(f"unknown renderer condition {condition!r}; use {', '.join(CONDITIONS)}")
    if condition == "A":
        return None
    if condition == "B-perfect":
        return Perceiver(PerfectReadings(), None, first_only, record)
    coef = load_avert(noise_path) if avert_coef is None else avert_coef
    if condition in RENDERED:
        return Perceiver(RenderedReadings(RENDERED[condition]), coef, first_only, record)
    return Perceiver(load_noise(condition.split("-")[0], noise_path), coef, first_only, record)
