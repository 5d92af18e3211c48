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
DICT_SHAPES = {"vector": (VECTOR_DIM,), "speech": (SPEECH_UNITS, 4), "face": (WINDOW, 3), "pose": (WINDOW, 3),
               "kappa": (len(MODALITIES),)}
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
