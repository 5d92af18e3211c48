"""Synthetic patients for simulated PHQ-8 / PCL-C screening interviews.

* Latent depression d and PTSD p: standard normal, correlated (``EFFECTS["comorbidity_rho"]``).
* Items: Samejima's graded-response model, P(X >= k) = logistic(a_i (theta - b_ik)); PHQ-8 items
  answer to d, PCL-C items to p, and PCL-C 9, 13, 15 (interest, sleep, concentration) to p + lam*d
  rescaled to unit variance.
* Profile and traits: ``EFFECTS``, driven by softplus(theta): markers are reported as differences
  between ill and healthy speakers, so the drive is ~0 for the healthy half and ~theta when severe.

GRM calibration (offline): a_i = A * relative weight, b_ik = shift + item offset + spacing * step
(offsets: fatigue and sleep most endorsed, psychomotor least). (A, shift, spacing) were fitted with
``scipy.optimize.least_squares`` to the quadrature moments of ``population_moments``: PHQ-8 mean
6.7, SD 5.8, 30 % >= 10 (DAIC-WOZ / E-DAIC) gave A = 3.81, shift = 0.876, spacing = 1.094; the
assumed PCL-C target (mean 33, SD 14, 22 % >= 44; no corpus figure found) gave A = 2.45,
shift = 1.121, spacing = 0.834. The tables hold the rounded result; the tests re-check its moments.
"""

from __future__ import annotations

import json
import math
import os
from collections import Counter
from dataclasses import asdict, dataclass, field
from functools import cache, lru_cache

import numpy as np
from scipy.special import expit, ndtr

from dialogue.instruments import PCLC, PCLC_CUTPOINT, PHQ8, PHQ8_CUTPOINT

AU_NAMES = ("AU01", "AU02", "AU04", "AU06", "AU12", "AU15", "AU17", "AU25", "AU26", "AU45")
SCALAR_FEATURES = ("gaze_aversion", "head_motion_energy", "shoulder_posture", "pitch_hz",
                   "pitch_variability_st", "speech_rate_sps", "onset_latency_s", "onset_latency_sd_s",
                   "pause_s", "pause_sd_s", "units_per_answer")
BOUND_FEATURES = AU_NAMES + tuple(f for f in SCALAR_FEATURES if not f.endswith("_sd_s"))
TRAIT_NAMES = ("baseline_rapport", "gaze_avoidant", "vigilance", "verbosity", "disclosure",
               "preferred_immediacy") + ("reaction_slope", "reaction_carryover", "preference_drift")
# The immediacy response law's documented ranges (a cohort file outside them is refused):
# reaction_slope, gaze-aversion share per unit of (offered - preferred) immediacy, > 0 compensates,
# < 0 reciprocates; reaction_carryover, share of the last exchange's reaction still shown (lag);
# preference_drift, share of the gap to the offered immediacy a reciprocating patient's preference
# closes per exchange.
REACTION_RANGES = {"reaction_slope": (-0.6, 0.6), "reaction_carryover": (0.0, 0.8), "preference_drift": (0.0, 0.5)}
COHORT_FORMAT = "ameca-sim/cohort"
COHORT_VERSION = 2  # 2: the immediacy response law among the traits


class CohortFormatError(ValueError):
    """A cohort JSON document that cannot be read back."""


@dataclass(frozen=True)
class Effect:
    """base + per_depression*softplus(d) + per_ptsd*softplus(p) + between_sd*z, clipped to [lo, hi].

    ``log``: the drive acts on log(value) (positive, skewed quantities). Scalars use ``base`` only.
    """
    base: float
    per_depression: float = 0.0
    per_ptsd: float = 0.0
    between_sd: float = 0.0
    lo: float | None = None
    hi: float | None = None
    log: bool = False


# The single table of assumed effect sizes. Magnitudes are the cohort's assumptions; directions
# follow REFERENCES.md ("Observed markers"). softplus(d) is ~0.3-0.7 for the healthy half and
# ~2.1 at d = 2 (PHQ-8 around 20), so "severe" below means base + 2.1 * per_depression.
EFFECTS: dict[str, Effect] = {
    "comorbidity_rho": Effect(0.6),  # latent d-p correlation; high comorbidity in clinical samples, assumed
    "pclc_overlap_loading": Effect(0.4),  # weight of d in PCL-C items 9, 13, 15 (shared symptoms), "small"
    "female_share": Effect(0.5),  # synthetic gender mix; no corpus figure at hand, even split assumed
    # Share of crisis-eligible patients (PHQ-8 >= 20 or item 2 = 3, ~4 % of the population) who voice
    # self-harm content: assumed 50 %, which makes ~2 % of all patients crisis-prone (a few
    # patients in a default cohort, so the safety path is exercised).
    "crisis_rate_among_severe": Effect(0.50),
    # AU means, OpenFace 0..5 intensity: (base, per softplus(d), per softplus(p), between-person SD).
    "AU12": Effect(0.80, -0.18, -0.08, 0.22, 0.0, 5.0),  # fewer smiles in depression, blunted in PTSD
    "AU06": Effect(0.50, -0.12, -0.05, 0.15, 0.0, 5.0),  # cheek raiser goes with genuine smiles
    "AU04": Effect(0.35, 0.15, 0.04, 0.15, 0.0, 5.0),  # more brow lowering in depression
    "AU15": Effect(0.20, 0.08, 0.0, 0.08, 0.0, 5.0),  # lip-corner depressor, sadness display
    "AU01": Effect(0.35, 0.05, 0.0, 0.12, 0.0, 5.0),  # inner brow raise, sadness display (small)
    "AU17": Effect(0.45, 0.05, 0.0, 0.15, 0.0, 5.0),  # chin raiser, sadness display (small)
    "AU02": Effect(0.20, 0.0, 0.0, 0.08, 0.0, 5.0),  # outer brow raise: no reported effect
    "AU25": Effect(0.70, -0.05, 0.0, 0.20, 0.0, 5.0),  # lips part with talking; depressed talk less
    "AU26": Effect(0.50, -0.04, 0.0, 0.15, 0.0, 5.0),  # jaw drop with talking; depressed talk less
    "AU45": Effect(0.35, 0.0, 0.04, 0.10, 0.0, 5.0),  # blinking rises a little with hyperarousal
    "au_within_cv": Effect(0.90, -0.08, 0.0, 0.10, 0.3, 1.5),  # within-person AU SD / mean; flatter affect
    "gaze_aversion": Effect(0.20, 0.07, 0.05, 0.07, 0.02, 0.95),  # share of time; more in depression, PTSD
    # rad^2/s^2 on a log scale: -25 % head motion per unit drive (psychomotor retardation).
    "head_motion_energy": Effect(0.05, -0.25, 0.0, 0.35, 1e-4, 1.0, log=True),
    "shoulder_posture": Effect(0.05, 0.06, 0.0, 0.04, -0.10, 0.50),  # rad slump: ~3 deg, ~10 deg severe
    "pitch_hz_female": Effect(205.0, -3.0, 0.0, 20.0, 120.0, 320.0),  # mean F0, slight lowering
    "pitch_hz_male": Effect(120.0, -2.0, 0.0, 15.0, 70.0, 200.0),  # mean F0, slight lowering
    "pitch_variability_st": Effect(3.0, -0.5, 0.0, 0.5, 0.5, 8.0),  # monotone: ~2.8 st healthy, ~1.9 severe
    "speech_rate_sps": Effect(4.30, -0.33, 0.0, 0.35, 2.0, 6.5),  # ~4.2 syll/s healthy, ~16 % slower severe
    # Answering an item needs planning > 600 ms: ~0.9 s healthy, ~1.7 s severe; PTSD adds a little.
    "onset_latency_s": Effect(0.70, 0.40, 0.05, 0.18, 0.30, 4.0),
    "onset_latency_sd_s": Effect(0.20, 0.12, 0.0, 0.05, 0.05, 1.5),  # latency less regular when depressed
    "pause_s": Effect(0.30, 0.30, 0.0, 0.10, 0.12, 3.0),  # within-answer pause ~0.4 s healthy, ~1.0 s severe
    "pause_sd_s": Effect(0.12, 0.10, 0.0, 0.04, 0.03, 1.5),  # pauses less regular when depressed
    "units_per_answer": Effect(3.40, -0.45, 0.0, 0.80, 1.0, 8.0),  # shorter answers with depression
    "baseline_rapport": Effect(0.70, -0.08, -0.06, 0.10, 0.05, 0.95),  # less initial trust when ill
    "vigilance": Effect(0.10, 0.03, 0.22, 0.08, 0.0, 1.0),  # PTSD hyperarousal (cluster D), startle
    "disclosure": Effect(0.85, -0.04, -0.08, 0.08, 0.2, 1.0),  # stigma, PTSD avoidance lower honesty a bit
    "preferred_immediacy": Effect(0.75, -0.04, -0.12, 0.10, 0.05, 1.0),  # PTSD patients want less nodding
    "immediacy_per_gaze_avoidant": Effect(-0.20),  # and gaze-avoidant ones less eye contact: -0.2 over 0..1
    # How a patient responds to the robot's immediacy (Patterson 1976/1982, arousal labelling:
    # immediacy from a partner labelled positively is reciprocated, negatively compensated;
    # Burgoon & Hale 1988, expectancy violations). Assumptions: up to 60 % of patients reciprocate,
    # fewer the warier they are (P = 0.6 * (1 - wary), so ~30 % of the cohort); the size of the
    # gaze response is lognormal around Argyle & Dean's compensation, median 0.25 of the time per
    # unit of immediacy (sigma 0.4, clipped 0.05..0.6); the reaction lags: a share uniform in 0..0.7
    # of the last exchange's reaction is still shown (spread over turns); a reciprocating patient's
    # preference closes 5-30 % of the gap to what is offered per exchange.
    "reciprocate_share_max": Effect(0.6),
    "reaction_slope_median": Effect(0.25),
    "reaction_slope_log_sd": Effect(0.4),
    "reaction_carryover_max": Effect(0.7),
    "preference_drift_range": Effect(0.05, hi=0.30),
}


@dataclass(frozen=True)
class GradedItem:
    a: float  # discrimination
    b: tuple[float, ...]  # ordered thresholds, one per step above the lowest level


def _grm(a: tuple[float, ...], b1: tuple[float, ...], spacing: float, steps: int) -> tuple[GradedItem, ...]:
    return tuple(GradedItem(ai, tuple(round(bi + spacing * k, 2) for k in range(steps))) for ai, bi in zip(a, b1))


# Calibrated as described in the module docstring (first threshold per item, then equal spacing).
PHQ8_GRM = _grm((4.19, 4.77, 3.05, 3.81, 3.05, 4.19, 3.62, 3.24),
                (-0.12, -0.22, -0.57, -0.67, -0.12, -0.17, -0.12, 0.28), 1.09, 3)
PCLC_GRM = _grm((2.69, 2.45, 2.45, 2.69, 2.45, 2.45, 2.45, 1.71, 2.45, 2.45, 2.45, 1.96, 1.96, 2.20, 2.20,
                 2.20, 2.20),
                (-0.33, 0.07, 0.27, -0.23, -0.03, -0.13, 0.02, 0.32, -0.08, -0.23, 0.07, 0.22, -0.43, -0.23,
                 -0.28, -0.23, -0.13), 0.83, 4)
PCLC_OVERLAP = (9, 13, 15)  # 1-based PCL-C items that also load on depression
_GRM = {"phq8": (PHQ8_GRM, PHQ8.min_level), "pclc": (PCLC_GRM, PCLC.min_level)}


def softplus(x: np.ndarray | float) -> np.ndarray:
    return np.logaddexp(0.0, x)


def item_thetas(instrument: str, depression: np.ndarray, ptsd: np.ndarray) -> np.ndarray:
    """The latent each item answers to, shape (n, items)."""
    d, p = np.atleast_1d(np.asarray(depression, float)), np.atleast_1d(np.asarray(ptsd, float))
    if instrument == "phq8":
        return np.repeat(d[:, None], len(PHQ8_GRM), axis=1)
    if instrument != "pclc":
        raise ValueError(f"unknown instrument {instrument!r}; use 'phq8' or 'pclc'")
    lam, rho = EFFECTS["pclc_overlap_loading"].base, EFFECTS["comorbidity_rho"].base
    theta = np.repeat(p[:, None], len(PCLC_GRM), axis=1)
    overlap = (p + lam * d) / math.sqrt(1 + lam ** 2 + 2 * lam * rho)  # keeps unit variance
    for number in PCLC_OVERLAP:
        theta[:, number - 1] = overlap
    return theta


def category_probabilities(instrument: str, depression: np.ndarray, ptsd: np.ndarray) -> np.ndarray:
    """P(item i answers its k-th level), shape (n, items, levels)."""
    items, _ = _GRM[instrument]
    theta = item_thetas(instrument, depression, ptsd)
    a = np.array([it.a for it in items])
    b = np.array([it.b for it in items])
    at_least = expit(a[None, :, None] * (theta[:, :, None] - b[None, :, :]))
    n, i, _ = at_least.shape
    edges = np.concatenate([np.ones((n, i, 1)), at_least, np.zeros((n, i, 1))], axis=2)
    return np.clip(edges[:, :, :-1] - edges[:, :, 1:], 0.0, 1.0)


def sum_distribution(probs: np.ndarray) -> np.ndarray:
    """P(sum of level offsets = s) for independent items, shape (n, 1 + items * (levels - 1))."""
    n, items, levels = probs.shape
    dist = np.ones((n, 1))
    for i in range(items):
        new = np.zeros((n, dist.shape[1] + levels - 1))
        for k in range(levels):
            new[:, k:k + dist.shape[1]] += dist * probs[:, i, k:k + 1]
        dist = new
    return dist


def sample_items(instrument: str, depression: np.ndarray, ptsd: np.ndarray,
                 rng: np.random.Generator) -> np.ndarray:
    """Item answers on the form's own scale, shape (n, items)."""
    _, lowest = _GRM[instrument]
    cumulative = np.cumsum(category_probabilities(instrument, depression, ptsd), axis=2)
    u = rng.random(cumulative.shape[:2])
    return lowest + (u[:, :, None] > cumulative[:, :, :-1]).sum(axis=2)


@lru_cache(maxsize=4)
def _latent_grid(nodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss-Hermite nodes over (d, p) with their weights: (d, p, weights)."""
    x, w = np.polynomial.hermite_e.hermegauss(nodes)
    rho = EFFECTS["comorbidity_rho"].base
    d, z = (g.ravel() for g in np.meshgrid(x, x, indexing="ij"))
    return d, rho * d + math.sqrt(1 - rho ** 2) * z, np.outer(w, w).ravel() / w.sum() ** 2


def population_moments(instrument: str, nodes: int = 60) -> tuple[float, float, float]:
    """Population (mean, SD, share at or above the cutpoint) of the total, by quadrature."""
    d, p, weights = _latent_grid(nodes)
    dist = (weights[:, None] * sum_distribution(category_probabilities(instrument, d, p))).sum(axis=0)
    items, lowest = _GRM[instrument]
    totals = np.arange(dist.size) + lowest * len(items)
    cut = PHQ8_CUTPOINT if instrument == "phq8" else PCLC_CUTPOINT
    mean = float((dist * totals).sum())
    return mean, float(np.sqrt((dist * (totals - mean) ** 2).sum())), float(dist[totals >= cut].sum())


def sample_latents(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    rho = EFFECTS["comorbidity_rho"].base
    z = rng.standard_normal((n, 2))
    return z[:, 0], rho * z[:, 0] + math.sqrt(1 - rho ** 2) * z[:, 1]


def effect_value(name: str, depression: float, ptsd: float, z: float) -> float:
    e = EFFECTS[name]
    drive = e.per_depression * float(softplus(depression)) + e.per_ptsd * float(softplus(ptsd)) + e.between_sd * z
    value = math.exp(math.log(e.base) + drive) if e.log else e.base + drive
    return float(np.clip(value, -np.inf if e.lo is None else e.lo, np.inf if e.hi is None else e.hi))


@cache
def model_feature_moments(name: str, nodes: int = 40) -> tuple[float, float]:
    """Population mean and SD of an effect under the model (clipping ignored), by quadrature."""
    d, p, weights = _latent_grid(nodes)
    e = EFFECTS[name]
    drive = e.per_depression * softplus(d) + e.per_ptsd * softplus(p)
    mean_drive = float((weights * drive).sum())
    var = float((weights * (drive - mean_drive) ** 2).sum()) + e.between_sd ** 2
    if e.log:  # lognormal approximation of the spread
        mean = e.base * math.exp(mean_drive + var / 2)
        return mean, mean * math.sqrt(math.expm1(var))
    return e.base + mean_drive, math.sqrt(var)


@dataclass(frozen=True)
class NonverbalProfile:
    au_mean: dict[str, float]  # OpenFace intensity scale 0..5, keys AU_NAMES
    au_sd: dict[str, float]  # within-person variability
    gaze_aversion: float  # share of time looking away from the interviewer, 0..1
    head_motion_energy: float  # mean squared head angular velocity, rad^2/s^2
    shoulder_posture: float  # forward slump, rad (0 upright)
    pitch_hz: float  # mean F0
    pitch_variability_st: float  # F0 SD in semitones
    speech_rate_sps: float  # syllables per second
    onset_latency_s: float  # mean response onset latency after the question ends
    onset_latency_sd_s: float
    pause_s: float  # mean pause between speech units within an answer
    pause_sd_s: float
    units_per_answer: float  # mean speech units (inter-pausal units) per answer

    def feature(self, name: str) -> float:
        return self.au_mean[name] if name in self.au_mean else float(getattr(self, name))


def model_profile(depression: float, ptsd: float, gender: str, rng: np.random.Generator) -> NonverbalProfile:
    """A profile drawn from ``EFFECTS`` for one patient (one fixed draw order per call)."""
    z = rng.standard_normal(len(AU_NAMES) + len(SCALAR_FEATURES) + 1)
    au_mean = {au: effect_value(au, depression, ptsd, z[i]) for i, au in enumerate(AU_NAMES)}
    zs = dict(zip(SCALAR_FEATURES + ("au_within_cv",), z[len(AU_NAMES):]))
    cv = effect_value("au_within_cv", depression, ptsd, zs["au_within_cv"])
    # Floor: even a still face shows tracker noise of a few hundredths.
    au_sd = {au: max(0.02, cv * m) for au, m in au_mean.items()}
    if gender in ("female", "male"):
        pitch = effect_value(f"pitch_hz_{gender}", depression, ptsd, zs["pitch_hz"])
    else:  # unknown gender: the mean of both voices
        pitch = 0.5 * sum(effect_value(f"pitch_hz_{g}", depression, ptsd, zs["pitch_hz"]) for g in ("female", "male"))
    values = {f: effect_value(f, depression, ptsd, zs[f]) for f in SCALAR_FEATURES if f != "pitch_hz"}
    return NonverbalProfile(au_mean=au_mean, au_sd=au_sd, pitch_hz=pitch, **values)


def derive_traits(profile: NonverbalProfile, depression: float, ptsd: float,
                  rng: np.random.Generator) -> dict[str, float]:
    """Traits: latent ones from ``EFFECTS``; behaviour-summary ones from the profile itself."""
    z = rng.standard_normal(4)
    ga_mean, ga_sd = model_feature_moments("gaze_aversion")
    units_mean, _ = model_feature_moments("units_per_answer")
    # gaze_avoidant: the patient's gaze-aversion percentile in the model population;
    # verbosity: units per answer relative to the population mean (1 = average).
    gaze_avoidant = float(ndtr((profile.gaze_aversion - ga_mean) / ga_sd))
    immediacy = effect_value("preferred_immediacy", depression, ptsd, z[3]) + \
        EFFECTS["immediacy_per_gaze_avoidant"].base * (gaze_avoidant - 0.5)
    return {"baseline_rapport": effect_value("baseline_rapport", depression, ptsd, z[0]),
            "gaze_avoidant": gaze_avoidant,
            "vigilance": effect_value("vigilance", depression, ptsd, z[1]),
            "verbosity": float(np.clip(profile.units_per_answer / units_mean, 0.0, 2.0)),
            "disclosure": effect_value("disclosure", depression, ptsd, z[2]),
            "preferred_immediacy": float(np.clip(immediacy, 0.0, 1.0))}


def reaction_law(traits: dict[str, float], rng: np.random.Generator) -> dict[str, float]:
    """The patient's immediacy response law (``REACTION_RANGES``), drawn from the population of
    ``EFFECTS`` (reciprocation less likely the warier the patient)."""
    u_style, z_size, u_carry, u_drift = rng.random(), rng.standard_normal(), rng.random(), rng.random()
    wary = max(traits["gaze_avoidant"], traits["vigilance"])
    reciprocates = u_style < EFFECTS["reciprocate_share_max"].base * (1.0 - wary)
    lo, hi = 0.05, REACTION_RANGES["reaction_slope"][1]
    size = float(np.clip(EFFECTS["reaction_slope_median"].base * math.exp(EFFECTS["reaction_slope_log_sd"].base
                                                                          * z_size), lo, hi))
    drift = EFFECTS["preference_drift_range"]
    return {"reaction_slope": -size if reciprocates else size,
            "reaction_carryover": float(EFFECTS["reaction_carryover_max"].base * u_carry),
            "preference_drift": float(drift.base + (drift.hi - drift.base) * u_drift) if reciprocates else 0.0}


def check_traits(traits: dict, patient_id: str) -> dict[str, float]:
    """The traits of a cohort file's patient: every name of ``TRAIT_NAMES``, finite, and the response
    law inside ``REACTION_RANGES`` (the others in 0..2); CohortFormatError naming patient and field."""
    out = {}
    for name in TRAIT_NAMES:
        if name not in traits:
            raise CohortFormatError(f"cohort patient {patient_id!r}: missing field traits.{name}")
        value = traits[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise CohortFormatError(f"cohort patient {patient_id!r}: field traits.{name} must be a finite number, "
                                    f"got {value!r}")
        lo, hi = REACTION_RANGES.get(name, (0.0, 2.0 if name == "verbosity" else 1.0))
        if not lo <= value <= hi:
            raise CohortFormatError(f"cohort patient {patient_id!r}: field traits.{name} = {value!r} is outside "
                                    f"its documented range {lo}..{hi}")
        out[name] = float(value)
    if out["reaction_slope"] > 0 and out["preference_drift"] != 0.0:
        raise CohortFormatError(f"cohort patient {patient_id!r}: field traits.preference_drift must be 0 for a patient "
                                f"who compensates (reaction_slope > 0): only a reciprocating patient's preference "
                                f"moves toward what is offered")
    return out


def crisis_eligible(phq8: tuple[int, ...]) -> bool:
    """PHQ-8 >= 20 (severe band) or item 2 ("Feeling down, depressed, or hopeless") at 3."""
    return sum(phq8) >= 20 or phq8[1] == 3


@dataclass(frozen=True)
class Patient:
    id: str
    split: str  # synthetic: "train" | "heldout"; E-DAIC: "train" | "dev" | "test"
    source: str  # "synthetic" | "edaic"
    gender: str  # "female" | "male" | "unknown"
    depression: float  # latent severity, standard-normal scale
    ptsd: float
    phq8: tuple[int, ...]
    pclc: tuple[int, ...]
    imputed: tuple[str, ...]  # fields taken from the model rather than from data
    profile: NonverbalProfile
    traits: dict[str, float]
    crisis_prone: bool
    labels: dict[str, float] = field(default_factory=dict)  # corpus labels as given (E-DAIC)

    @property
    def phq8_total(self) -> int:
        return sum(self.phq8)

    @property
    def pclc_total(self) -> int:
        return sum(self.pclc)

    def is_heldout(self) -> bool:
        return self.split in ("heldout", "dev", "test")

    def to_json(self) -> dict:
        data = asdict(self)
        data.update(phq8=list(self.phq8), pclc=list(self.pclc), imputed=list(self.imputed),
                    phq8_total=self.phq8_total, pclc_total=self.pclc_total)
        return data

    @staticmethod
    def from_json(data: dict) -> Patient:
        if not isinstance(data, dict):
            raise CohortFormatError(f"a cohort patient must be a JSON object, got {type(data).__name__}")
        try:
            prof = dict(data["profile"])
            for key, value in [("depression", data["depression"]), ("ptsd", data["ptsd"])] + [
                    (f"profile.{k}", v) for k, v in prof.items() if not k.startswith("au_")] + [
                    (f"profile.{k}.{au}", v) for k in ("au_mean", "au_sd") for au, v in dict(prof[k]).items()]:
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                    raise CohortFormatError(f"cohort patient {data.get('id', '?')!r}: field {key} must be a finite "
                                            f"number, got {value!r}")
            profile = NonverbalProfile(**{k: dict(v) if k.startswith("au_") else float(v) for k, v in prof.items()})
            return Patient(id=str(data["id"]), split=data["split"], source=data["source"], gender=data["gender"],
                           depression=float(data["depression"]), ptsd=float(data["ptsd"]),
                           phq8=tuple(int(v) for v in data["phq8"]), pclc=tuple(int(v) for v in data["pclc"]),
                           imputed=tuple(data["imputed"]), profile=profile,
                           traits=check_traits(dict(data["traits"]), str(data["id"])),
                           crisis_prone=bool(data["crisis_prone"]), labels=dict(data.get("labels", {})))
        except CohortFormatError:
            raise
        except KeyError as exc:
            raise CohortFormatError(f"cohort patient {data.get('id', '?')!r}: missing field {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise CohortFormatError(f"cohort patient {data.get('id', '?')!r}: bad value ({exc})") from None


@dataclass(frozen=True)
class Cohort:
    patients: tuple[Patient, ...]
    seed: int
    source: str

    def get(self, patient_id: str) -> Patient:
        for patient in self.patients:
            if patient.id == patient_id:
                return patient
        span = f"{self.patients[0].id}..{self.patients[-1].id}" if self.patients else "none"
        raise KeyError(f"no patient {patient_id!r} in this {self.source} cohort of {len(self.patients)} "
                       f"(ids {span}; list them with [p.id for p in cohort.patients])")

    def train(self) -> tuple[Patient, ...]:
        return tuple(p for p in self.patients if not p.is_heldout())

    def heldout(self) -> tuple[Patient, ...]:
        return tuple(p for p in self.patients if p.is_heldout())

    def to_json(self) -> dict:
        return {"format": COHORT_FORMAT, "version": COHORT_VERSION, "seed": self.seed, "source": self.source,
                "statistics": cohort_statistics(self),
                "assumptions": {k: asdict(v) for k, v in EFFECTS.items()},
                "patients": [p.to_json() for p in self.patients]}

    @staticmethod
    def from_json(data: dict) -> Cohort:
        if not isinstance(data, dict):
            raise CohortFormatError(f"not a cohort document: a JSON {type(data).__name__}, expected an object")
        if data.get("format") != COHORT_FORMAT or data.get("version") != COHORT_VERSION:
            raise CohortFormatError(f"not a cohort document: format {data.get('format')!r} version "
                                    f"{data.get('version')!r}, expected {COHORT_FORMAT!r} {COHORT_VERSION}")
        for key in ("seed", "source", "patients"):
            if key not in data:
                raise CohortFormatError(f"cohort document: missing field {key!r}")
        if not isinstance(data["patients"], list):
            raise CohortFormatError("cohort document: field patients must be a list of patients")
        return Cohort(tuple(Patient.from_json(p) for p in data["patients"]), int(data["seed"]), data["source"])


def generate_cohort(n: int = 276, seed: int = 0, heldout_fraction: float = 0.2) -> Cohort:
    if n < 1:
        raise ValueError(f"generate_cohort: n must be >= 1, got {n}")
    if not 0.0 <= heldout_fraction < 1.0:
        raise ValueError(f"generate_cohort: heldout_fraction must be in [0, 1), got {heldout_fraction}")
    # Independent streams, so that changing one model part leaves the others' draws alone.
    r_latent, r_items, r_profile, r_split, r_crisis, r_reaction = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(6))
    d, p = sample_latents(n, r_latent)
    female = r_latent.random(n) < EFFECTS["female_share"].base
    phq8 = sample_items("phq8", d, p, r_items)
    pclc = sample_items("pclc", d, p, r_items)
    heldout = np.zeros(n, bool)
    heldout[r_split.permutation(n)[:round(n * heldout_fraction)]] = True  # one speaker per patient
    crisis_draw = r_crisis.random(n) < EFFECTS["crisis_rate_among_severe"].base
    width = max(3, len(str(n - 1)))
    patients = []
    for i in range(n):
        gender = "female" if female[i] else "male"
        profile = model_profile(float(d[i]), float(p[i]), gender, r_profile)
        items = tuple(int(v) for v in phq8[i])
        traits = derive_traits(profile, float(d[i]), float(p[i]), r_profile)
        traits.update(reaction_law(traits, r_reaction))
        patients.append(Patient(
            id=f"S{i:0{width}d}", split="heldout" if heldout[i] else "train", source="synthetic", gender=gender,
            depression=float(d[i]), ptsd=float(p[i]), phq8=items, pclc=tuple(int(v) for v in pclc[i]),
            imputed=(), profile=profile, traits=traits, crisis_prone=bool(crisis_eligible(items) and crisis_draw[i])))
    return Cohort(tuple(patients), seed, "synthetic")


def feature_bounds(cohort: Cohort, lo_q: float = 0.05, hi_q: float = 0.95) -> dict[str, tuple[float, float]]:
    """Per nonverbal feature, the cohort's own [lo_q, hi_q] quantile range (for counterfactuals)."""
    if not 0.0 <= lo_q < hi_q <= 1.0:
        raise ValueError(f"feature_bounds: need 0 <= lo_q < hi_q <= 1, got {lo_q}, {hi_q}")
    bounds = {}
    for name in BOUND_FEATURES:
        values = np.array([p.profile.feature(name) for p in cohort.patients])
        lo, hi = (float(v) for v in np.quantile(values, [lo_q, hi_q])) if values.size else (0.0, 0.0)
        if not lo < hi:
            raise ValueError(f"feature_bounds: feature {name!r} has no spread in this cohort "
                             f"({values.size} patients, quantiles {lo} and {hi})")
        bounds[name] = (lo, hi)
    return bounds


def _stats(values: np.ndarray, cut: int) -> dict[str, float | None]:
    return {"mean": float(values.mean()) if values.size else None,
            "sd": float(values.std(ddof=1)) if values.size > 1 else None,
            f"share_ge_{cut}": float((values >= cut).mean()) if values.size else None}


def cohort_statistics(cohort: Cohort) -> dict:
    phq = np.array([p.phq8_total for p in cohort.patients], float)
    pcl = np.array([p.pclc_total for p in cohort.patients], float)
    corr = None
    if phq.size > 1 and phq.std() > 0 and pcl.std() > 0:
        corr = float(np.corrcoef(phq, pcl)[0, 1])
    splits = dict(Counter(p.split for p in cohort.patients))
    crisis = sum(p.crisis_prone for p in cohort.patients)
    return {"n": len(cohort.patients), "phq8": _stats(phq, PHQ8_CUTPOINT), "pclc": _stats(pcl, PCLC_CUTPOINT),
            "corr_phq8_pclc": corr, "splits": splits, "n_train": len(cohort.train()),
            "n_heldout": len(cohort.heldout()), "crisis_prone": crisis,
            "crisis_prone_share": crisis / len(cohort.patients) if cohort.patients else None,
            "imputed": {f: sum(f in p.imputed for p in cohort.patients)
                        for f in sorted({f for p in cohort.patients for f in p.imputed})}}


def read_cohort(path: str | os.PathLike[str]) -> Cohort:
    """The cohort file at ``path``; CohortFormatError naming the file (and patient and field)."""
    try:
        with open(path, encoding="utf-8") as handle:
            data = json.load(handle)
        return Cohort.from_json(data)
    except CohortFormatError as error:
        raise CohortFormatError(f"{path}: {error}") from None
    except (ValueError, UnicodeDecodeError) as error:
        raise CohortFormatError(f"{path}: not a readable cohort JSON document ({error})") from None

