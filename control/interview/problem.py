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
# Feature noise: what a perception stack gets wrong after one turn (the face and pose features'
# error comes from reading the window's frames, control.interview.perceived).
LOG_NOISE_SD = 0.15  # multiplicative (lognormal sigma) noise on pitch variability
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


def read_fitted(path, fmt: str, what: str, command: str) -> dict:
    """A fitted-parameter JSON file of format ``fmt`` (the perception-error model, the rule
    parameters); ValueError in one line naming the file (and ``command``, which writes it)."""
    from twin.atomic import read_format_json

    return read_format_json(path, fmt, what, command)


def perceived_rows(core, rows: np.ndarray, first_only: bool) -> np.ndarray:
    """Which of ``rows`` a perception hook (frames or speech) reads: each sub-environment's first
    episode only (evaluation plays first episodes), or every row."""
    return core.episodes[rows] == 1 if first_only else np.ones(len(rows), bool)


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


def combine_posteriors(first, second, asked):
    """An item's posterior over levels: the first answer's, multiplied by the clarification's and
    renormalised where one was ``asked`` (independent answers to the same item). Rows of (n, L)."""
    product = first * second
    total = product.sum(1, keepdims=True)
    combined = np.where(total > 0, product / np.where(total > 0, total, 1.0), second)
    return np.where(np.asarray(asked, bool)[:, None], combined, first)


def item_metrics(first: dict, second: dict, asked, rapport, posterior, true_index, n_levels, max_wait_s,
                 overlap_yield_s: float):
    """The ten metrics of one item (``spaces.METRIC_NAMES``), each in [0, 1], rows over patients.

    ``first`` and ``second`` (the clarification exchange, counted where ``asked``) hold arrays:
    ``natural`` (the full answer's length: onset, units, pauses), ``duration`` (question end to
    the robot's next words), ``wasted``, ``gap`` (response gap), ``onset``, ``overlap``, ``cut``
    (interrupted), ``good`` and ``bc`` (backchannels), ``level`` (-1: no usable level). Returns
    (metrics (n, 10), the item's totals: wasted, overlap, good, bc)."""
    c = np.asarray(asked, bool).astype(float)
    n_ex = 1.0 + c
    usable = np.where(c > 0, (second["level"] >= 0) | (first["level"] >= 0), first["level"] >= 0)
    target = first["natural"] + COMFORTABLE_GAP_S + c * (second["natural"] + COMFORTABLE_GAP_S)
    spent = first["duration"] + c * second["duration"]
    totals = {k: first[k] + c * second[k] for k in ("wasted", "overlap", "good", "bc")}

    def align(e):
        return np.exp(-np.abs(e["gap"] - np.maximum(e["onset"], LATENCY_FLOOR_S)) / LATENCY_SCALE_S)

    expected = (posterior * np.arange(posterior.shape[1])).sum(1)
    metrics = np.stack([
        usable.astype(float),
        rapport,
        1.0 - np.abs(expected - true_index) / (n_levels - 1),
        np.where(spent > 0, np.minimum(1.0, target / np.where(spent > 0, spent, 1.0)), 1.0),
        1.0 - totals["wasted"] / (max_wait_s * n_ex),
        (align(first) + c * align(second)) / n_ex,
        1.0 - totals["overlap"] / (overlap_yield_s * n_ex),
        1.0 - c,
        ((1.0 - first["cut"]) + c * (1.0 - second["cut"])) / n_ex,
        np.where(totals["bc"] > 0, totals["good"] / np.where(totals["bc"] > 0, totals["bc"], 1.0), 1.0),
    ], axis=1)
    return np.clip(metrics, 0.0, 1.0), totals


def screening(map_index, asked, phq8_true, pclc_true) -> dict:
    """The screening outcome of the per-item most likely levels (``map_index`` (n, 25), an index
    into each item's scale) against the true totals:
    ``{phq8,pclc}_{map_total,true_total,error,positive,true_positive,correct,complete,answered,partial_total}``.
    An instrument is complete when every one of its items was asked; only then do ``map_total``,
    ``positive`` and ``correct`` carry a verdict (where it is incomplete they are filled as if the
    unasked items were at the minimum, and must be read through ``complete``; ``partial_total`` is
    the total of the items answered, ``answered`` how many)."""
    from dialogue.instruments import PCLC, PCLC_CUTPOINT, PHQ8, PHQ8_CUTPOINT

    n_phq = len(PHQ8.items)
    map_index = np.asarray(map_index)
    asked = np.asarray(asked)
    answered_mask = np.arange(N_STEPS)[None, :] < asked.reshape(-1, 1)
    levels = map_index + np.where(np.arange(N_STEPS) < n_phq, PHQ8.min_level, PCLC.min_level)[None, :]
    out = {}
    for name, true, cut, items in (("phq8", phq8_true, PHQ8_CUTPOINT, slice(0, n_phq)),
                                   ("pclc", pclc_true, PCLC_CUTPOINT, slice(n_phq, N_STEPS))):
        instrument_levels = levels[:, items]
        total = instrument_levels.sum(1)  # the unasked at their most likely level: read through complete
        answered = answered_mask[:, items].sum(1)
        complete = answered == instrument_levels.shape[1]
        true = np.array(true)  # a copy: the caller's table is refilled at autoreset
        out.update({f"{name}_map_total": total, f"{name}_true_total": true, f"{name}_error": total - true,
                    f"{name}_positive": total >= cut, f"{name}_true_positive": true >= cut,
                    f"{name}_correct": (total >= cut) == (true >= cut), f"{name}_complete": complete,
                    f"{name}_answered": answered,
                    f"{name}_partial_total": np.where(answered_mask[:, items], instrument_levels, 0).sum(1)})
    return out


def screening_verdicts(raw: dict, row: int, why: str | None = None) -> dict:
    """``screening``'s arrays, one row, as {instrument: verdict} (``dialogue.instruments.verdict``):
    no total, verdict or correctness where an instrument is incomplete (``why``: the reason then)."""
    from dialogue.instruments import verdict

    return {name: verdict(name, int(raw[f"{name}_answered"][row]),
                          int(raw[f"{name}_map_total"][row]) if bool(raw[f"{name}_complete"][row])
                          else int(raw[f"{name}_partial_total"][row]), int(raw[f"{name}_true_total"][row]), why=why)
            for name in ("phq8", "pclc")}


# The greeting exchange before the first item: its onset latency and pause vary around the
# patient's profile with this lognormal sigma, its speech rate with GREETING_RATE_SD.
GREETING_TIMING_SD, GREETING_RATE_SD = 0.2, 0.08


def to_unit(x, lo, hi):
    """The features' normalisation: (x - lo) / (hi - lo) clipped to [0, 1]."""
    return np.clip((np.asarray(x, float) - lo) / (hi - lo), 0.0, 1.0)


def turn_features(onset_s, last_pause_s, rate_sps, confidence, progress, pitch_variability_st, rapport, z):
    """The 10 turn features ``x_t`` (``spaces.FEATURE_NAMES``), rows over patients, each mapped onto
    [0, 1]: the audio, text and progress features and the rapport proxy, the pitch variability and
    the proxy perturbed by the standard normals ``z`` (n, 2: pitch, rapport proxy). The face and
    pose features (affect, gaze aversion, head motion; columns 3-5) are 0 here: they are read from
    the window's frames (``control.interview.perceived``)."""
    z = np.asarray(z, float)
    pitch = pitch_variability_st * np.exp(LOG_NOISE_SD * z[:, 0])
    proxy = rapport + RAPPORT_PROXY_SD * z[:, 1]
    none = np.zeros(np.shape(proxy))
    columns = (to_unit(onset_s, 0.0, ONSET_MAX_S), to_unit(last_pause_s, 0.0, PAUSE_MAX_S),
               to_unit(rate_sps, *RATE_RANGE_SPS), none, none, none, to_unit(pitch, 0.0, PITCH_VAR_MAX_ST),
               np.clip(np.asarray(confidence, float), 0.0, 1.0), to_unit(proxy, 0.0, 1.0), np.asarray(progress, float))
    return np.stack(np.broadcast_arrays(*columns), axis=1)
