"""Observation layouts of ``AmecaInterview-v0``, in one place for the environments and the learners.

``"vector"`` (default): ``Box(0, 1, (20,))`` = ``[x_t ‖ w]``, ``x_t`` the 10 turn-level features
(``FEATURE_NAMES``), ``w`` the 10 preference weights.

``"dict"``: the vector plus short windows of what the robot perceived during the last answer and
the per-modality reliability κ (1 = channel present, 0 = dropped), for the fusion encoder:

* ``speech`` ``(SPEECH_UNITS, 4)``: one row per heard speech unit (up to 6): duration / 4 s,
  the pause after it / 8 s (0 after the last), the prosodic end-of-turn cue heard there, 1 if
  the row is a unit (0 rows are padding).
* ``face`` ``(WINDOW, 3)``: 8 samples spread over the answer: AU12 / 5, AU04 / 5, gaze aversion
  (0 looking at the robot, 1 looking away).
* ``pose`` ``(WINDOW, 3)``: 8 samples of head angular speed (yaw, pitch, roll) / 1 rad/s.
* ``kappa`` ``(3,)``: reliability of audio, face, pose (``MODALITIES`` order).
* ``history`` ``(45,)`` (``HISTORY_NAMES``): what an attentive interviewer knows of how the
  interview has gone: the robot's last executed action (normalised onto the box), what that turn
  did (interrupted, wasted wait / 9 s, backchannel precision, clarification asked); how the
  patient's perceived gaze aversion has followed the immediacy offered, read by one estimator
  from the perceived shares in every renderer condition (``reaction_estimate``: 0.5 + the ridge
  slope of each turn's aversion share on the immediacy offered in the exchange before it, over
  the whole interview so far; ``share_change``: 0.5 + this turn's share minus the mean of the
  earlier ones); the running means of the first nine turn features over the turns where their
  modality was present and the mean immediacy offered; and, per turn for the last
  ``HISTORY_TURNS`` turns (most recent first), the immediacy offered, the aversion share
  perceived after it (0 where there is none yet or the face was not seen) and whether the face
  was seen then (1 / 0: a share of 0 is a patient who never looked away). All zeros at the
  greeting except the means (the greeting's own features) and 0.5 for the two estimates.

A dropped modality is all zeros in its window and in its vector features (``MODALITIES``), and its
κ is 0. All values are float32 in [0, 1].
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

FEATURE_NAMES = ("onset_latency", "mean_pause", "speech_rate", "affect", "gaze_aversion", "head_motion",
                 "pitch_variability", "confidence", "rapport_proxy", "progress")
METRIC_NAMES = ("coverage", "rapport", "balance", "pace", "wait_efficiency", "latency_alignment",
                "overlap_free", "clarity", "cut_consistency", "backchannel_precision")
# Which vector features a dropped modality blanks (confidence comes from the text, progress from
# the interview: never masked; the rapport proxy is read from the face: smiles and gaze).
MODALITIES = {"audio": (0, 1, 2, 6), "face": (3, 4, 8), "pose": (5,)}
WINDOW_OF = {"audio": "speech", "face": "face", "pose": "pose"}
# Nonverbal vector features a counterfactual may vary (the words, progress and w stay).
NONVERBAL_FEATURES = (3, 4, 5, 6)
VECTOR_DIM = 20
SPEECH_UNITS = 6
WINDOW = 8
SPEECH_DURATION_MAX_S, SPEECH_PAUSE_MAX_S = 4.0, 8.0
AU_MAX = 5.0
HEAD_SPEED_MAX_RAD_S = 1.0
HISTORY_TURNS = 8
HISTORY_NAMES = (("last_latency", "last_max_wait", "last_backchannel_rate", "last_tolerance", "last_immediacy",
                  "last_interrupted", "last_wasted_wait", "last_backchannel_precision", "last_clarification",
                  "reaction_estimate", "share_change")
                 + tuple(f"mean_{name}" for name in FEATURE_NAMES[:9]) + ("mean_immediacy",)
                 + tuple(f"offered_{k}" for k in range(1, HISTORY_TURNS + 1))
                 + tuple(f"share_{k}" for k in range(1, HISTORY_TURNS + 1))
                 + tuple(f"seen_{k}" for k in range(1, HISTORY_TURNS + 1)))
HISTORY_DIM = len(HISTORY_NAMES)
WASTED_WAIT_MAX_S = 9.0  # the box's longest maximum wait
DICT_SHAPES = {"vector": (VECTOR_DIM,), "speech": (SPEECH_UNITS, 4), "face": (WINDOW, 3), "pose": (WINDOW, 3),
               "kappa": (len(MODALITIES),), "history": (HISTORY_DIM,)}
OBSERVATIONS = ("vector", "dict")


def observation_space(kind: str) -> spaces.Space:
    """The single-environment observation space of ``kind`` ("vector" or "dict")."""
    if kind == "vector":
        return spaces.Box(0.0, 1.0, shape=(VECTOR_DIM,), dtype=np.float32)
    if kind == "dict":
        return spaces.Dict({k: spaces.Box(0.0, 1.0, shape=s, dtype=np.float32) for k, s in DICT_SHAPES.items()})
    raise ValueError(f"observation must be one of {OBSERVATIONS}, got {kind!r}")


def vector_part(obs) -> np.ndarray:
    """The 20-D ``[x_t ‖ w]`` of either layout (single or batched)."""
    return np.asarray(obs["vector"] if isinstance(obs, dict) else obs)


_FLAT_SIZES = {k: int(np.prod(s)) for k, s in DICT_SHAPES.items()}
DICT_FLAT_DIM = sum(_FLAT_SIZES.values())


def flatten(obs) -> np.ndarray:
    """A batch of observations as rows of float32 (the dict layout's parts concatenated in
    ``DICT_SHAPES`` order), for a replay buffer; the vector layout passes through."""
    if not isinstance(obs, dict):
        return np.asarray(obs, np.float32)
    n = np.shape(obs["vector"])[0]
    return np.concatenate([np.asarray(obs[k], np.float32).reshape(n, -1) for k in DICT_SHAPES], axis=1)


def unflatten(flat: np.ndarray) -> dict[str, np.ndarray]:
    """Inverse of ``flatten`` for the dict layout."""
    flat = np.asarray(flat, np.float32)
    if flat.ndim != 2 or flat.shape[1] != DICT_FLAT_DIM:
        raise ValueError(f"flat dict observations are (n, {DICT_FLAT_DIM}), got {flat.shape}")
    out, start = {}, 0
    for key, shape in DICT_SHAPES.items():
        out[key] = flat[:, start:start + _FLAT_SIZES[key]].reshape(-1, *shape)
        start += _FLAT_SIZES[key]
    return out
