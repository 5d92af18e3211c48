"""The decision problem's fixed parts, in one place for the environment, its batched core, the
reference policy, the counterfactuals and the turn manager: the items, the feature normalisation,
the perception noise, the metric constants, the default cohort and the argument checks.

Every number here is an assumption, named once with why.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from dialogue.cohort import Cohort, generate_cohort
from dialogue.protocol import ITEMS, N_ITEMS

__all__ = ["ITEMS", "N_STEPS", "default_cohort", "check_split", "check_p", "check_preference"]

N_STEPS = N_ITEMS  # one item per step: 8 PHQ-8 + 17 PCL-C
COMFORTABLE_GAP_S = 1.0  # pace target: the full answer plus a comfortable 1 s gap
LATENCY_FLOOR_S = 0.2  # shortest gap humans produce between turns (~0.2 s)
LATENCY_SCALE_S = 0.75  # alignment falls to 1/e at this mismatch from the patient's own latency
# Feature noise: what a perception stack gets wrong after one turn.
AFFECT_NOISE_SD = 0.15  # AU units
GAZE_NOISE_SD = 0.05  # share of time
LOG_NOISE_SD = 0.15  # multiplicative (lognormal sigma) noise on head-motion energy, pitch variability
RAPPORT_PROXY_SD = 0.08
# Normalisation ranges, mapping each feature onto [0, 1] (clipped).
ONSET_MAX_S, PAUSE_MAX_S = 3.0, 2.0
RATE_RANGE_SPS = (2.0, 6.5)
AFFECT_RANGE = (-1.0, 1.0)  # AU12 - AU04
LOG10_HEAD_RANGE = (-4.0, 0.0)  # rad^2/s^2
PITCH_VAR_MAX_ST = 6.0


@lru_cache(maxsize=8)
def default_cohort(n: int = 276, seed: int = 0) -> Cohort:
    """The synthetic cohort (cached: every environment of a run shares it)."""
    return generate_cohort(n, seed)


def check_split(split: str) -> str:
    if split not in ("train", "heldout"):
        raise ValueError(f"split must be 'train' or 'heldout', got {split!r}")
    return split


def check_p(p) -> float:
    p = float(p)
    if not (math.isfinite(p) and 0.0 <= p <= 1.0):
        raise ValueError(f"modality_dropout must be in [0, 1], got {p!r}")
    return p


def check_preference(preference):
    """"dirichlet", "fixed" or 10 non-negative weights (returned normalised)."""
    if isinstance(preference, str):
        if preference not in ("dirichlet", "fixed"):
            raise ValueError(f"preference must be 'dirichlet', 'fixed' or 10 weights, got {preference!r}")
        return preference
    w = np.asarray(preference, dtype=float)
    if w.shape != (10,) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError("preference weights must be 10 finite non-negative numbers, not all 0")
    return w / w.sum()
