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
AU04 intensities of the face window's samples, the jaw opening at the syllables of the patient's
speech at its rate and resting in its pause, blinks at the patient's own rate; the head on a random walk whose per-axis speeds are the pose window's; the patient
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
the mean per-frame κ_face over the frames with a face found (off-face frames are the robot's
look, not the reader's reliability: the look share is reported on its own), κ_pose = the mean
κ_pose (the lower of the pair's two) over the frame pairs usable for head motion; a perfect
reader's κ is 1 wherever it has a face. AU intensities are the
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
from twin.perception import BLINK_AU45, REST_JAW_MAX, SPEECH_JAW_MAX

CONDITIONS = ("A", "B-perfect", "B", "B'", "B-noise", "B'-noise")
RENDERED = {"B": "train", "B'": "heldout"}
NOISE_PATH = Path(__file__).with_name("data") / "perception_noise.json"
NOISE_FORMAT = "ameca-sim/perception-noise/2"
STREAM = 0xFACE5  # entropy beside a sub-environment's seed for the frames' own draws
FRAME_DT_S = 0.25  # spacing of the window's frames (4 Hz; assumption)
LOOK_SHARE_AT_LOWEST = 0.6  # the robot's eye on the face at the lowest immediacy offered (assumption)
# Gaze aversion as a combined eye-head turn: for a 30° gaze shift the head takes about a third
# (Freedman & Sparks 1997; the split is an assumption), with the eyes and head a little down.
AVERT_EYE_YAW, AVERT_EYE_PITCH = 0.35, -0.10
AVERT_HEAD_YAW, AVERT_HEAD_PITCH = 0.18, -0.08
# AU26 at a syllable's nucleus while talking (SPEECH_JAW_MAX) and of a relaxed jaw in a pause
# (REST_JAW_MAX), a blink's deepest AU45 (BLINK_AU45): twin.perception's assumptions, whose
# interview-shaped renders use the same.
# Blinks: a Poisson process at the patient's own rate, each blink BLINK_S long; a frame caught
# in one shows AU45 by the lid's phase, up to BLINK_AU45. Spontaneous rates in conversation are
# roughly 10-30 a minute (Bentivoglio et al. 1997); the per-patient range is an assumption.
BLINK_RATE_PER_MIN = (10.0, 30.0)
BLINK_S = 0.3
TALK_DEFAULTS = {"rate": 4.0, "pause": 0.5, "blink": 17.0}  # syllables/s, s, per minute, where a caller gives none
HEAD_OFFSET_SD = 0.08  # rad, a patient's resting head pose about frontal (assumption)
FOUND = 0.5  # face-found threshold on the extractor's probability
N_AVERT_FEATURES = 4  # avert_features


def _rng(seed: int, episode: int, t: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(episode), int(t), STREAM])


# Per frame, the uniforms a window's states are drawn from (``FRAME_DRAWS`` per frame; the last three
# columns of a window's first two frames are the window's own draws: aversion, then speech).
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


def patient_blink_rate(patient_index: int) -> float:
    """A patient's spontaneous blink rate (per minute), the same in every window and condition."""
    return float(np.random.default_rng([int(patient_index), STREAM, 0xB1]).uniform(*BLINK_RATE_PER_MIN))


def frame_states(truth: dict) -> dict:
    """Per row and frame, what the frame shows (``twin.perception`` order), vectorised: ``aus``
    (n, W, 6), ``pose`` (n, W, 6: gaze yaw / pitch, head yaw / pitch / roll, posture), ``look``
    (n, W) bool (the robot's eye on the face), ``averted`` (n, W) bool.

    ``truth``: the window's AU12 / AU04 samples (n, W), the aversion ``share`` (n,), head
    ``speed`` (n, W, 3), the immediacy ``offered`` (n,), the patient's resting ``rest`` (n, 3) and
    ``posture`` (n,), the frame uniforms ``frame_u`` (n, W, FRAME_DRAWS), and the patient's
    speech ``rate`` (syllables/s), ``pause`` (s) and ``blink`` rate (per minute), each (n,)
    (``TALK_DEFAULTS`` where absent). The patient looks away in one episode per window lasting
    round(share · W) frames (randomly rounded, so the share is kept on average) starting at a
    random frame. The jaw follows the speech: the window holds one pause of the turn's pause
    length, and while talking the jaw opens at each syllable (AU26 = SPEECH_JAW_MAX · |sin(π ·
    rate · t + φ)|, φ the window's own), closed to rest in the pause. Blinks come at the
    patient's rate."""
    from scipy.special import ndtri

    from twin.perception import AUS, POSE_RANGE

    u = np.asarray(truth["frame_u"], float)
    n = u.shape[0]
    frames = np.arange(WINDOW)[None, :]
    aus = np.zeros((n, WINDOW, len(AUS)))
    aus[:, :, AUS.index("AU12")] = np.clip(truth["au12"], 0.0, AU_MAX)
    aus[:, :, AUS.index("AU04")] = np.clip(truth["au04"], 0.0, AU_MAX)
    def talk(key):
        return np.broadcast_to(np.asarray(truth.get(key, TALK_DEFAULTS[key]), float), (n,))

    seconds = frames * FRAME_DT_S
    pause_frames = np.clip(np.round(talk("pause") / FRAME_DT_S), 0, WINDOW - 1)
    pause_start = np.floor(u[:, 1, F_ROUND] * (WINDOW - pause_frames + 1))
    paused = (frames >= pause_start[:, None]) & (frames < (pause_start + pause_frames)[:, None])
    syllable = np.abs(np.sin(np.pi * (talk("rate")[:, None] * seconds + u[:, 1, F_START, None])))
    aus[:, :, AUS.index("AU26")] = np.where(paused, REST_JAW_MAX * u[:, :, F_JAW], SPEECH_JAW_MAX * syllable)
    p_blink = np.clip(talk("blink") / 60.0 * BLINK_S, 0.0, 1.0)[:, None]  # the share of time a lid is moving
    phase = u[:, :, F_BLINK] / np.maximum(p_blink, 1e-9)
    aus[:, :, AUS.index("AU45")] = np.where(phase < 1.0, BLINK_AU45 * np.sin(np.pi * np.clip(phase, 0.0, 1.0)), 0.0)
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
    (``face_confidence``, ``reliability`` (κ_face), optionally ``kappa_pose``, ``aus``, ``pose``;
    (n, W[, k]))."""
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
    # κ over the frames a channel used: an off-face frame is the robot's look, not the reader's
    # reliability (the look share is its own number)
    kappa_face = np.where(any_face, (reliab * found).sum(1) / np.maximum(n_found, 1), 0.0)
    reliab_pose = readings.get("kappa_pose", reliab)
    pair_kappa = np.minimum(reliab_pose[:, 1:], reliab_pose[:, :-1])
    kappa_pose = np.where(n_pairs > 0, (pair_kappa * pairs).sum(1) / np.maximum(n_pairs, 1), 0.0)
    return {"affect": affect, "share": share, "energy": energy, "face": face_window, "pose": pose_window,
            "kappa_face": kappa_face, "kappa_pose": kappa_pose, "face_found": any_face,
            "pose_found": n_pairs > 0, "frames_found": found.mean(1), "look_share": found.mean(1)}


# --- the per-frame readings: perfect, rendered, or drawn from the error model ----------------------

class PerfectReadings:
    """A perfect reader of the frame states: a face on exactly the frames the robot's eye is on
    it, every AU, angle and aversion as it is (condition A, and B-perfect)."""

    needs_rng = False

    def __call__(self, states: dict, patients: np.ndarray, rngs) -> dict:
        look = states["look"].astype(float)
        return {"face_confidence": look, "reliability": look, "kappa_pose": look, "aus": states["aus"].copy(),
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
        from twin.camera import Motion

        self.rig = Rig()
        self.motion = Motion()
        self.extractor = Extractor.load()
        self.gaze = GazeReader.load()
        self.frames = 0

    def __call__(self, states: dict, patients: np.ndarray, rngs: list[np.random.Generator]) -> dict:
        from twin.perception import Truth, draw_camera

        n = len(patients)
        if n == 0:
            return {"face_confidence": np.zeros((0, WINDOW)), "reliability": np.zeros((0, WINDOW)),
                    "kappa_pose": np.zeros((0, WINDOW)), "aus": np.zeros((0, WINDOW, 6)),
                    "pose": np.zeros((0, WINDOW, 6))}
        names = [self.appearances[int(p) % len(self.appearances)] for p in patients for _ in range(WINDOW)]
        frames, eyes = [], []
        for i, g in enumerate(rngs):
            light = np.full(WINDOW, g.uniform(*self.light))
            rows = slice(i * WINDOW, (i + 1) * WINDOW)
            # the robot's eye as the twin moves it: a measured stretch of its fixation error and
            # speed, one exposure and compression per window
            truth = Truth(states["aus"][i], states["pose"][i], states["look"][i], names[rows], light,
                          draw_camera(WINDOW, g, window=WINDOW, motion=self.motion))
            f, e = self.rig.render(truth, g, fovea=True)
            frames.append(f)
            eyes.append(e)
        frames, eyes = np.concatenate(frames), np.concatenate(eyes)
        self.frames += len(frames)
        out = self.extractor(frames)
        out["pose"][:, 0:2] = self.gaze(eyes)  # eye-in-head gaze from the fovea
        return {k: np.asarray(out[k]).reshape((n, WINDOW) + np.shape(out[k])[1:])
                for k in ("face_confidence", "reliability", "kappa_pose", "aus", "pose")}

    def close(self) -> None:
        self.rig.close()


def _channel_at(name: str) -> tuple[str, int]:
    """Where a channel sits in frame states and readings: ("aus", AU column) or ("pose", column)."""
    from twin.perception import AUS, POSE

    return ("aus", AUS.index(name)) if name in AUS else ("pose", POSE.index(name))


MAX_NOISE_WINDOWS = 600  # recorded windows kept per condition (the file stays about 0.3 MB)


class PerceptionNoise:
    """The perception-error model: per-frame readings drawn given the truth, fitted to rendered
    windows (``fit``). Per channel: reading = a + b · truth + a residual; the residuals are not
    drawn from a parametric law but resampled, whole windows at a time, from rendered windows of
    the same appearance, together with each frame's face probability, κ_face and κ_pose. So a
    frame's κ and its errors come as the pair they were rendered as (κ predicts error here as it
    does in the renders), and a window keeps its shared errors (light, exposure, appearance) and
    its frame-to-frame ones. Frames where the robot's eye is off the face draw their face
    probability and κ from the off-face quantiles."""

    CHANNELS = ("AU12", "AU04", "gaze_yaw", "gaze_pitch", "head_yaw", "head_pitch", "head_roll")

    def __init__(self, model: dict):
        self.model = model
        windows = model["windows"]
        self.group = np.array([w["appearance"] for w in windows], int)
        # each window's look frames cycled to W slots: (K, W, 3 + channels)
        packed = []
        for w in windows:
            rec = np.column_stack([w["face_confidence"], w["kappa_face"], w["kappa_pose"], np.asarray(w["residual"], float)])
            packed.append(rec[np.arange(WINDOW) % len(rec)])
        self.packed = np.asarray(packed, float)

    @staticmethod
    def channels(arrays: dict) -> dict[str, np.ndarray]:
        """Each of ``CHANNELS`` as an (n, W) view of frame states or readings."""
        return {name: arrays[kind][:, :, column] for name in PerceptionNoise.CHANNELS
                for kind, column in [_channel_at(name)]}

    @staticmethod
    def fit(states: dict, readings: dict, appearances: int, seed: int = 0) -> dict:
        """Per channel, on frames with a face in view and found: reading = a + b · truth by least
        squares; then each window's look frames are kept with their residuals, face probability
        and κ (patient p shown as appearance p mod ``appearances``), at most
        ``MAX_NOISE_WINDOWS`` of them."""
        look = states["look"]
        look_of = np.asarray(states["patient"]) % appearances
        truth, read = PerceptionNoise.channels(states), PerceptionNoise.channels(readings)
        found = (readings["face_confidence"] > FOUND) & look
        if found.sum() < 16:
            raise ValueError("too few frames with a face found to fit the perception-error model")
        channels, residual = {}, []
        for name in PerceptionNoise.CHANNELS:
            x, y = truth[name][found], read[name][found]
            b, a = np.polyfit(x, y, 1) if np.ptp(x) > 0 else (0.0, float(np.mean(y)))
            residual.append(read[name] - (a + b * truth[name]))
            channels[name] = {"a": float(a), "b": float(b), "sd": float(np.std(y - (a + b * x))),
                              "r": float(np.corrcoef(x, y)[0, 1]) if np.ptp(x) > 0 and np.ptp(y) > 0 else 0.0}
        residual = np.stack(residual, 2)
        kappa_pose = readings.get("kappa_pose", readings["reliability"])
        usable = np.flatnonzero(look.any(1))
        g = np.random.default_rng([seed, 0x5EED])
        keep = np.sort(g.choice(usable, size=min(MAX_NOISE_WINDOWS, len(usable)), replace=False))
        windows = []
        for i in keep:
            m = look[i]
            windows.append({"appearance": int(look_of[i]),
                            "face_confidence": np.round(readings["face_confidence"][i][m], 4).tolist(),
                            "kappa_face": np.round(readings["reliability"][i][m], 4).tolist(),
                            "kappa_pose": np.round(kappa_pose[i][m], 4).tolist(),
                            "residual": np.round(residual[i][m], 4).tolist()})
        q = np.linspace(0.0, 1.0, 21)
        quantiles = {}
        for key in ("face_confidence", "reliability"):
            v = readings[key][~look]
            quantiles[f"{key}_away"] = np.quantile(v, q).tolist() if v.size else [0.0] * len(q)
        return {"format": NOISE_FORMAT, "channels": channels, "quantiles": quantiles, "appearances": appearances,
                "windows": windows, "frames": int(look.size), "frames_with_face": int(found.sum())}

    def __call__(self, states: dict, patients: np.ndarray, rngs: list[np.random.Generator]) -> dict:
        from twin.perception import AUS

        n = len(patients)
        q = np.linspace(0.0, 1.0, 21)
        look = states["look"]
        n_look = int(self.model.get("appearances", 1))
        pick = np.empty(n, int)
        u = np.empty((n, WINDOW))
        for i, g in enumerate(rngs):
            group = int(patients[i]) % n_look
            same = np.flatnonzero(self.group == group)
            pool = same if same.size else np.arange(len(self.group))
            pick[i] = pool[int(g.integers(pool.size))]
            u[i] = g.random(WINDOW)
        slot = np.cumsum(look, axis=1) - 1  # the k-th look frame takes the window's k-th record
        rec = self.packed[pick[:, None], np.clip(slot, 0, WINDOW - 1)]  # (n, W, 3 + channels)
        away = {key: np.interp(u, q, self.model["quantiles"][f"{key}_away"]) for key in ("face_confidence", "reliability")}
        conf = np.where(look, rec[:, :, 0], away["face_confidence"])
        kappa_face = np.where(look, rec[:, :, 1], away["reliability"])
        kappa_pose = np.where(look, rec[:, :, 2], away["reliability"])
        aus = np.zeros((n, WINDOW, len(AUS)))
        pose = states["pose"].copy()
        read = {"aus": aus, "pose": pose}
        truth = self.channels(states)
        for c, name in enumerate(self.CHANNELS):
            p = self.model["channels"][name]
            array, column = _channel_at(name)
            read[array][:, :, column] = p["a"] + p["b"] * truth[name] + np.where(look, rec[:, :, 3 + c], 0.0)
        aus = np.clip(aus, 0.0, AU_MAX)
        return {"face_confidence": conf, "reliability": kappa_face, "kappa_pose": kappa_pose, "aus": aus, "pose": pose}


def _read_model(path: Path) -> dict:
    return pr.read_fitted(path, NOISE_FORMAT, "perception-error model", "python -m control.experiments.fit_perception")


def load_noise(condition: str, path: Path = NOISE_PATH) -> PerceptionNoise:
    data = _read_model(path)
    try:
        model = data["conditions"][condition]
        _ = [model["channels"][c]["b"] for c in PerceptionNoise.CHANNELS], model["quantiles"]
        noise = PerceptionNoise(model)
    except (KeyError, TypeError, ValueError, IndexError):
        raise ValueError(f"{path}: field conditions.{condition} is missing or incomplete") from None
    if not len(noise.packed) or not np.all(np.isfinite(noise.packed)):
        raise ValueError(f"{path}: field conditions.{condition}.windows must hold finite recorded windows")
    return noise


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
        keep = pr.perceived_rows(core, rows, self.first_only)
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


def hearer(condition: str, first_only: bool = True, cache_dir=None, noise_path: Path = NOISE_PATH):
    """The speech hook of a renderer condition (``control.interview.heard``): B hears the answers
    voiced in the voices the audio analysis was tuned on, B′ in held-out voices; B-noise and
    B′-noise draw the audio errors B and B′ heard (the error model's ``audio`` part); None for A
    and B-perfect (the patient model's audio features)."""
    if condition not in CONDITIONS:
        raise ValueError(f"unknown renderer condition {condition!r}; use {', '.join(CONDITIONS)}")
    from control.interview.heard import Hearer, NoiseHearer

    if condition in RENDERED:
        return Hearer(RENDERED[condition], first_only=first_only, cache_dir=cache_dir)
    if condition.endswith("-noise"):
        base = condition.split("-")[0]
        model = _read_model(noise_path).get("conditions", {}).get(base, {}).get("audio")
        try:
            return NoiseHearer(model, first_only)
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{noise_path}: field conditions.{base}.audio is missing or incomplete "
                             "(python -m control.experiments.fit_perception)") from None
    return None
