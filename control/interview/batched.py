"""The event-level interview, batched: many patients stepped at once in numpy.

The same decision problem and the same patient model as the text level (``control.interview.env`` with
``engine="text"``): every draw the text patient makes (disclosure, hedges, answer structure,
unit count, unit rates, pauses and thinking pauses, onset latency, prosodic cues) and every rule
of the turn (``dialogue.turns.simulate_turn``), of rapport (``PatientAgent.react``) and of the
metrics is reproduced here with the same constants, vectorised over patients. Only the words
are not composed and read at run time: they come from the answer bank
(``control.interview.answer_bank``), which the text patient's composer and the real interpreter filled
offline. ``tests/control/test_batched.py`` holds the two levels together statistically.

Randomness: sub-environment i has its own ``numpy.random.Generator`` (``default_rng(seed + i)``
at ``reset(seed=seed)``); at every episode start it draws the patient, the preference weights
and a fixed-layout block of every uniform and normal the episode can need. So sub-environment i
of a batch and a single environment (``AmecaInterviewEnv``, engine "fast", ``reset(seed=seed +
i)``) produce the same numbers, episode after episode.

All sub-environments run in lockstep (every episode is 25 steps). Autoreset is Gymnasium's
SAME_STEP mode: at the step that ends the episodes, the returned observations already start the
next ones, and ``infos["final_obs"]`` holds the last ones.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from control.interview import answer_bank
from control.interview import problem as pr
from control.interview.perceived import FRAME_DRAWS, patient_blink_rate, patient_pose
from control.interview.problem import N_STEPS, check_p, check_preference, check_split, default_cohort
from control.interview.spaces import (
    HISTORY_TURNS,
    METRIC_NAMES,
    MODALITIES,
    SPEECH_DURATION_MAX_S,
    SPEECH_PAUSE_MAX_S,
    SPEECH_UNITS,
    WASTED_WAIT_MAX_S,
    WINDOW,
    observation_space,
)
from control.interview.wear_surrogate import features as wear_features
from control.interview.wear_surrogate import load as load_surrogate
from dialogue import patient as pm
from dialogue.cohort import Cohort
from dialogue.instruments import PCLC, PHQ8
from dialogue.protocol import CLARIFY_S, QUESTION_S, needs_clarification
from dialogue.safety import detect_crisis
from dialogue.turns import (
    ACTION_HIGH,
    ACTION_LOW,
    BACKCHANNEL_ELIGIBLE_S,
    BACKCHANNEL_LANDS_S,
    BACKCHANNEL_MIN_GAP_S,
    BACKCHANNEL_ONSET_S,
    CUE_THRESHOLD_AT_ZERO,
    CUE_THRESHOLD_SLOPE,
    MAX_BACKCHANNELS_PER_ANSWER,
    OVERLAP_YIELD_S,
)

N_PHQ = len(PHQ8.items)
MAX_PAUSES = pm.MAX_UNITS - 1
# Fixed layout of one exchange's draws (uniforms U, normals Z) and one observation's normals O.
U_VAGUE, U_UNDER, U_EXTRA, U_DIGRESS, U_WHERE, U_HEDGE, U_ENTRY, U_UNITS = range(8)
U_THINK = slice(8, 13)
U_END_CUE = 13
U_PAUSE_CUE = slice(14, 19)
U_BACKCHANNEL = slice(19, 24)
N_U = 24
Z_RATE = slice(0, 6)
Z_PAUSE = slice(6, 11)
Z_LONG = slice(11, 16)
Z_ONSET = 16
Z_CUE = slice(17, 22)
Z_END_CUE = 22
Z_NO_PROSODY = slice(23, 29)  # pause cues then the end cue, heard without prosody
N_Z = 29
# (0-2: normals the synthesised face features once drew, kept so every other draw of a seed stays put)
O_PITCH, O_PROXY, O_G_ONSET, O_G_PAUSE, O_G_RATE = range(3, 8)
O_FACE = slice(8, 8 + 3 * WINDOW)
O_POSE = slice(8 + 3 * WINDOW, 8 + 6 * WINDOW)
N_O = 8 + 6 * WINDOW
# Crisis content (dialogue.patient.crisis_plan): per episode one uniform per item for the plan and
# one for which of the patient model's crisis sentences is voiced. Whether the detector catches a
# sentence is read once per sentence (``crisis_sentence``), so the environment escalates exactly
# where the text interview's detector would.
N_CRISIS_U = pm.N_CRISIS_DRAWS
FRAME_STREAM = 0xF4A3E  # entropy added to a sub-environment's seed for its frames' own stream
# Life used by a typical item (reference policy, 256 episodes, measured with the surrogate).
WEAR_PER_TYPICAL_ITEM = 1.1e-6
HARDWARE_METRIC = "hardware_economy"


def hardware_economy(wear) -> np.ndarray:
    """The optional 11th metric: 1 for an item that wears nothing, 0.5 for a typical item's wear,
    0 at twice that or more (linear, so its weight trades wear against the rest at a fixed rate)."""
    return np.clip(1.0 - 0.5 * np.asarray(wear, float) / WEAR_PER_TYPICAL_ITEM, 0.0, 1.0)


def check_hardware_weight(value):
    """None (off: the paper's ten metrics) or a weight in [0, 1)."""
    if value is None:
        return None
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"hardware_weight must be a number in [0, 1) or None, got {value!r}") from None
    if not (np.isfinite(value) and 0.0 <= value < 1.0):
        raise ValueError(f"hardware_weight must be in [0, 1) (the share of the preference given to wear), "
                         f"got {value!r}")
    return value
TRAINABLE_PERCEPTION = ("A", "B-perfect", "B-noise", "B'-noise")


def check_perception(value: str) -> str:
    """A renderer condition an environment can train under: "A" (a perfect reader of the frame
    states), "B-perfect" (the same reader through the rendered conditions' hook: equal to A) or the
    perception-error model of B / B′ (rendering every frame is for evaluation only)."""
    if value not in TRAINABLE_PERCEPTION:
        raise ValueError(f"perception must be one of {', '.join(TRAINABLE_PERCEPTION)}, got {value!r} (the rendered "
                         "conditions B and B' are evaluated by `ameca-sim robustness --renderer swap`; train "
                         "under their error model, B-noise or B'-noise)")
    return value


# PR ablation (assumption): without prosody the robot judges turn ends from lexical and syntactic
# completion alone, which keeps 40 % of the cue's contrast and adds noise of SD 0.15.
NO_PROSODY_CONTRAST, NO_PROSODY_NOISE_SD = 0.4, 0.15


_TABLES: dict[int, tuple[Cohort, dict]] = {}


def _patient_table(cohort: Cohort) -> dict[str, np.ndarray]:
    """Every per-patient number the simulation reads, as arrays over ``cohort.patients`` (cached
    per cohort object: a Cohort holds dicts, so it cannot be a cache key itself)."""
    hit = _TABLES.get(id(cohort))
    if hit is not None and hit[0] is cohort:
        return hit[1]
    if len(_TABLES) >= 8:
        _TABLES.clear()
    ps = cohort.patients
    prof = [p.profile for p in ps]
    t = {"baseline": np.array([p.traits["baseline_rapport"] for p in ps]),
         "disclosure": np.array([p.traits["disclosure"] for p in ps]),
         "verbosity": np.array([p.traits["verbosity"] for p in ps]),
         "preferred": np.array([p.traits["preferred_immediacy"] for p in ps]),
         **{key: np.array([p.traits[key] for p in ps]) for key in pm.RESPONSE_LAW},
         "wary": np.array([max(p.traits["gaze_avoidant"], p.traits["vigilance"]) for p in ps]),
         "crisis_prone": np.array([p.crisis_prone for p in ps]),
         "rate": np.array([f.speech_rate_sps for f in prof]),
         "pause_s": np.array([f.pause_s for f in prof]),
         "onset_mean": np.array([f.onset_latency_s for f in prof]),
         "units": np.array([f.units_per_answer for f in prof]),
         "pitch_var": np.array([f.pitch_variability_st for f in prof]),
         "gaze": np.array([f.gaze_aversion for f in prof]),
         "head": np.array([f.head_motion_energy for f in prof]),
         "au12": np.array([f.au_mean["AU12"] for f in prof]), "au04": np.array([f.au_mean["AU04"] for f in prof]),
         "au12_sd": np.array([f.au_sd["AU12"] for f in prof]), "au04_sd": np.array([f.au_sd["AU04"] for f in prof])}
    t["pause_mu"], t["pause_sigma"] = pm.lognormal_params(t["pause_s"], [f.pause_sd_s for f in prof])
    t["onset_mu"], t["onset_sigma"] = pm.lognormal_params([f.onset_latency_s for f in prof],
                                                        [f.onset_latency_sd_s for f in prof])
    t["long_mu"] = np.log(np.maximum(pm.THINK_MEDIAN_PER_PAUSE_S * t["pause_s"], 1e-3))
    t["p_think"] = pm.think_probability(t["pause_s"])
    t["contrast"], t["cue_sd"] = pm.prosody(t["pitch_var"], np.array([p.depression for p in ps]))
    # True level per item as an index into the item's scale (PHQ-8 0..3 -> 0..3, PCL-C 1..5 -> 0..4).
    t["true_index"] = np.array([[lv - PHQ8.min_level for lv in p.phq8] + [lv - PCLC.min_level for lv in p.pclc]
                                for p in ps])
    t["phq8_total"] = np.array([p.phq8_total for p in ps])
    t["pclc_total"] = np.array([p.pclc_total for p in ps])
    rest = [patient_pose(i) for i in range(len(ps))]
    t["rest_yaw"], t["rest_pitch"], t["rest_roll"] = (np.array([r[0][k] for r in rest]) for k in range(3))
    t["blink"] = np.array([patient_blink_rate(i) for i in range(len(ps))])
    t["posture"] = np.array([r[1] for r in rest])
    t["index"] = {p.id: i for i, p in enumerate(ps)}
    _TABLES[id(cohort)] = (cohort, t)
    return t


_JITTER_MU, _JITTER_SIGMA = (float(v) for v in pm.lognormal_params(1.0, pm.UNIT_RATE_JITTER))
_N_LEVELS = np.array([len(PHQ8.levels)] * N_PHQ + [len(PCLC.levels)] * len(PCLC.items))
_LEVEL_AXIS = np.arange(answer_bank.MAX_LEVELS)


def _poisson_cdf(lam: np.ndarray, kmax: int) -> np.ndarray:
    """P(N <= k) for k = 0..kmax-1, per row (for inverse-CDF draws from one uniform)."""
    k = np.arange(kmax)
    log_pmf = -lam[:, None] + k * np.log(np.maximum(lam[:, None], 1e-300)) - np.array([math.lgamma(i + 1) for i in k])
    return np.cumsum(np.exp(log_pmf), axis=1)



_RISK_TIERS: np.ndarray | None = None
TIER_NONE, TIER_POSSIBLE, TIER_CRISIS = 0, 1, 2


# The history's reaction estimate (assumption): a ridge prior worth offered immediacy varied by
# about 0.22 over one turn pair (0.05 in squared units), so a robot that never varies what it
# offers reads no reaction, and the estimate grows with evidence over the whole interview.
REACTION_RIDGE = 0.05


def reaction_slope(pairs) -> np.ndarray:
    """The ridge slope of the perceived aversion share on the immediacy offered in the exchange
    before it, from the sums (n, Σ offered, Σ share, Σ offered², Σ offered·share) over turns."""
    pairs = np.asarray(pairs, float)
    count = np.maximum(pairs[:, 0], 1.0)
    sxx = pairs[:, 3] - pairs[:, 1] ** 2 / count
    sxy = pairs[:, 4] - pairs[:, 1] * pairs[:, 2] / count
    return np.where(pairs[:, 0] >= 2, sxy / (np.maximum(sxx, 0.0) + REACTION_RIDGE), 0.0)


def crisis_sentence(index: int) -> str:
    """The patient model's risk statement ``index`` as the patient says it."""
    return pm.risk_sentence(index)


def risk_tiers() -> np.ndarray:
    """Per risk statement of the patient model, the safety detector's tier (TIER_NONE, TIER_POSSIBLE
    or TIER_CRISIS), read once per process."""
    global _RISK_TIERS
    if _RISK_TIERS is None:
        code = {"none": TIER_NONE, "possible": TIER_POSSIBLE, "crisis": TIER_CRISIS}
        _RISK_TIERS = np.array([code[detect_crisis(crisis_sentence(k)).tier] for k in range(len(pm.RISK_STATEMENTS))])
    return _RISK_TIERS


class InterviewCore:
    """The simulation itself, for ``n`` patients in lockstep (no Gymnasium API; see the classes below)."""

    def __init__(self, n: int, cohort: Cohort, observation: str = "vector", split: str = "train",
                 preference="dirichlet", modality_dropout: float = 0.0, drop_rapport_reward: bool = False,
                 prosody: bool = True):
        if int(n) < 1:
            raise ValueError(f"num_envs must be >= 1, got {n}")
        self.n = int(n)
        self.cohort = cohort
        observation_space(observation)  # ValueError on an unknown layout
        self.observation = observation
        self.split = check_split(split)
        self.preference = check_preference(preference)
        self.p_drop = check_p(modality_dropout)
        self.bank = answer_bank.load()
        self.table = _patient_table(cohort)
        self.pools = {s: np.array([self.table["index"][p.id] for p in pool], dtype=np.int64)
                      for s, pool in (("train", cohort.train()), ("heldout", cohort.heldout()))}
        self.rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(self.n)]
        # The frames of every window (control.interview.perceived.frame_states) draw from a stream of
        # their own, so they leave every other draw of a seed as it was.
        self.frame_rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(self.n)]
        self.t = np.zeros(self.n, dtype=np.int64)  # per sub-environment: a crisis ends an episode early
        self.drop_rapport_reward, self.prosody = bool(drop_rapport_reward), bool(prosody)
        # Optional hook: timeline of one exchange -> (n, MAX_PAUSES) bool "this backchannel landed
        # before the patient resumed" (control.closed_loop.session plays the exchange on the twin).
        self.landing = None
        # Wear surrogate (control.interview.wear_surrogate, fitted to closed-loop twin sessions): life used
        # per item from what the turn did. ``hardware_weight`` (None: off) adds the hardware-economy
        # metric as the 11th entry of the metric vector with that share of the preference.
        self.wear_coef = load_surrogate()
        self.hardware_weight = None
        # Optional hook (control.interview.perceived.Perceiver): the face and pose features of each
        # observation perceived from rendered frames, or from the perception-error model.
        self.perceive = None
        # Optional hook (control.interview.heard.Hearer): the audio features of each answer heard
        # from its espeak-ng voicing in the rendered conditions.
        self.hear = None
        self.seeds = [0] * self.n
        self.episodes = np.zeros(self.n, np.int64)  # episodes started per sub-environment since seeding

    # -- episodes -----------------------------------------------------------------------------

    def seed(self, seeds) -> None:
        self.rngs = [np.random.default_rng(s) for s in seeds]
        self.seeds = [int(s) for s in seeds]
        self.episodes = np.zeros(self.n, np.int64)
        self.frame_rngs = [np.random.default_rng([int(s), FRAME_STREAM]) for s in seeds]

    def start(self, split: str | None = None, modality_dropout: float | None = None, patient_index=None,
              rows=None, crisis_uniforms=None):
        """Begin a new episode in every sub-environment (``rows``: a bool mask, only those); returns
        (obs, info) for the restarted rows. ``crisis_uniforms`` (50 numbers) replaces the episode's
        crisis draws (``dialogue.patient.crisis_draws(seed)``, so one seed discloses at the same item
        in every mode)."""
        split = self.split if split is None else check_split(split)
        self.p_episode = self.p_drop if modality_dropout is None else check_p(modality_dropout)
        pool = self.pools[split]
        if pool.size == 0:
            raise ValueError(f"the cohort has no {split} patients")
        n = self.n
        rows = np.arange(n) if rows is None else np.flatnonzero(np.asarray(rows, bool))
        if rows.size == n:  # a full start lays out every per-episode array
            self.w, self.patient = np.empty((n, 10)), np.zeros(n, np.int64)
            self.U, self.Z = np.empty((n, N_STEPS, 2, N_U)), np.empty((n, N_STEPS, 2, N_Z))
            self.D, self.O = np.empty((n, N_STEPS + 1, len(MODALITIES))), np.empty((n, N_STEPS + 1, N_O))
            self.P = {k: np.zeros(n, v.dtype) for k, v in self.table.items() if isinstance(v, np.ndarray) and v.ndim == 1}
            self.P["true_index"] = np.zeros((n, N_STEPS), np.int64)
            self.rapport, self.last_pause, self.episode_return = np.zeros(n), np.zeros(n), np.zeros(n)
            self.posteriors = np.zeros((n, N_STEPS, answer_bank.MAX_LEVELS))
            self.crisis, self.crisis_phrase = np.zeros((n, N_STEPS), bool), np.zeros((n, N_STEPS), np.int64)
            self.probing_stopped = np.zeros(n, bool)
            self.F = np.zeros((n, N_STEPS + 1, WINDOW, FRAME_DRAWS))
            self.preferred, self.shown = np.zeros(n), np.zeros(n)
            self.h_last = np.zeros((n, 9))
            self.h_sum, self.h_count = np.zeros((n, 11)), np.zeros((n, 11))
            self.h_pairs = np.zeros((n, 5))  # n, Σ offered, Σ share, Σ offered², Σ offered·share
            self.h_offered, self.h_share = np.zeros((n, HISTORY_TURNS)), np.zeros((n, HISTORY_TURNS))
            self.h_seen = np.zeros((n, HISTORY_TURNS))
        m = rows.size
        # Three generator calls per sub-environment and episode (a block of uniforms, one of normals,
        # the crisis uniforms) keep resets cheap; the layout is fixed, so every draw has its place.
        n_u, n_d = N_STEPS * 2 * N_U, (N_STEPS + 1) * len(MODALITIES)
        n_z = N_STEPS * 2 * N_Z
        uniforms = np.empty((m, 11 + n_u + n_d))
        normals = np.empty((m, n_z + (N_STEPS + 1) * N_O))
        crisis_u = np.empty((m, N_CRISIS_U))
        for j, i in enumerate(rows):
            g = self.rngs[i]
            uniforms[j] = g.random(uniforms.shape[1])
            normals[j] = g.standard_normal(normals.shape[1])
            crisis_u[j] = g.random(N_CRISIS_U)
        self.F[rows] = np.stack([self.frame_rngs[i].random((N_STEPS + 1, WINDOW, FRAME_DRAWS)) for i in rows])
        if crisis_uniforms is not None:
            crisis_u[:] = np.asarray(crisis_uniforms, float).reshape(N_CRISIS_U)
        pick = np.minimum((uniforms[:, 0] * pool.size).astype(np.int64), pool.size - 1)
        patient = pool[pick] if patient_index is None else np.full(m, int(patient_index))
        self.patient[rows] = patient
        if isinstance(self.preference, str) and self.preference == "dirichlet":
            e = -np.log1p(-uniforms[:, 1:11])  # Dirichlet(1, ..., 1) = normalised unit exponentials
            w = e / e.sum(1, keepdims=True)
        else:
            w = np.tile(np.full(10, 0.1) if isinstance(self.preference, str) else self.preference, (m, 1))
        if self.drop_rapport_reward:  # TR ablation: rapport carries no weight; the rest renormalised
            w[:, 1] = 0.0
            total = w.sum(1, keepdims=True)
            w = np.where(total > 0, w / np.where(total > 0, total, 1.0), 1.0 / 9.0)
            w[:, 1] = 0.0
        self.w[rows] = w
        self.U[rows] = uniforms[:, 11:11 + n_u].reshape(m, N_STEPS, 2, N_U)
        self.D[rows] = uniforms[:, 11 + n_u:].reshape(m, N_STEPS + 1, len(MODALITIES))
        self.Z[rows] = normals[:, :n_z].reshape(m, N_STEPS, 2, N_Z)
        self.O[rows] = normals[:, n_z:].reshape(m, N_STEPS + 1, N_O)
        for k in self.P:
            self.P[k][rows] = self.table[k][patient]
        self.crisis[rows] = pm.crisis_plan(self.P["crisis_prone"][rows], crisis_u[:, :N_STEPS])
        self.crisis_phrase[rows] = pm.risk_statement_index(crisis_u[:, N_STEPS:])
        self.probing_stopped[rows] = False
        self.episodes[rows] += 1
        self.rapport[rows] = self.P["baseline"][rows]
        self.preferred[rows], self.shown[rows] = self.P["preferred"][rows], 0.0
        self.t[rows] = 0
        self.posteriors[rows] = 0.0
        self.episode_return[rows] = 0.0
        o = self.O[rows, 0]
        sd, rate_sd = pr.GREETING_TIMING_SD, pr.GREETING_RATE_SD
        self.last_pause[rows] = np.exp(np.log(np.maximum(self.P["pause_s"][rows], 1e-3)) + sd * o[:, O_G_PAUSE])
        heard = {"onset": self.P["onset_mean"][rows] * np.exp(sd * o[:, O_G_ONSET]),
                 "pause": self.last_pause[rows], "rate": self.P["rate"][rows] * np.exp(rate_sd * o[:, O_G_RATE]),
                 "confidence": np.zeros(m), "speech": None, "turn": None}
        obs, kappa = self._observe(heard, rows)
        return obs, {"patient_index": patient.copy(), "kappa": kappa, "w": w.copy()}

    # -- one step -------------------------------------------------------------------------------

    def step(self, actions: np.ndarray):
        a = np.asarray(actions, dtype=float)
        if a.shape != (self.n, 5):
            raise ValueError(f"actions must have shape ({self.n}, 5), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("actions must be finite (NaN or infinite entry)")
        if np.any(self.t >= N_STEPS):
            raise RuntimeError("the episode has ended; start a new one")
        a = np.clip(a, ACTION_LOW, ACTION_HIGH)
        t, rows = self.t.copy(), np.arange(self.n)
        n_levels = _N_LEVELS[t]
        everyone = np.ones(self.n, bool)
        # Risk language in the first answer (dialogue.protocol): probing stops, so no clarification
        # from here on; at the crisis tier the episode ends after this item with the hand-over, at the
        # possible-risk tier the interview goes on, flagged for clinician review.
        tier = np.where(self.crisis[rows, t], risk_tiers()[self.crisis_phrase[rows, t]], TIER_NONE)
        crisis, possible = tier == TIER_CRISIS, tier == TIER_POSSIBLE
        self.probing_stopped |= tier > TIER_NONE
        first = self._exchange(a, 0, everyone)
        clar = needs_clarification(first["posterior"].max(1), 0, self.probing_stopped)
        self._first_confidence = first["posterior"].max(1)
        second = self._exchange(a, 1, clar)
        second["duration"] = second["duration"] + CLARIFY_S[t]
        posterior = pr.combine_posteriors(first["posterior"], second["posterior"], clar)
        self.posteriors[rows, t] = posterior
        c = clar.astype(float)
        metrics, totals = pr.item_metrics(first, second, clar, self.rapport, posterior,
                                          self.P["true_index"][rows, t], n_levels, a[:, 1], OVERLAP_YIELD_S)
        good, bcs, wasted, overlap = totals["good"], totals["bc"], totals["wasted"], totals["overlap"]
        reward = (self.w * metrics).sum(1)  # row-wise sums: the same bits at any batch size
        question_s, clarify_s = QUESTION_S[t], CLARIFY_S[t]
        wear = wear_features(question_s + first["duration"] + c * (clarify_s + second["duration"]),
                             question_s + c * clarify_s, bcs, a[:, 4]) @ self.wear_coef
        economy = hardware_economy(wear)
        if self.hardware_weight is not None:  # w = [(1 - w_hw) w_10, w_hw] over the 11 metrics
            metrics = np.concatenate([metrics, economy[:, None]], axis=1)
            reward = (1.0 - self.hardware_weight) * reward + self.hardware_weight * economy
        self.episode_return += reward
        last = {k: np.where(clar.reshape((-1,) + (1,) * (np.ndim(first[k]) - 1)), second[k], first[k])
                for k in ("obs_onset", "obs_mean_pause", "obs_rate", "speech", "kappa_audio")}
        turn = {"action01": (a - ACTION_LOW) / (ACTION_HIGH - ACTION_LOW)}  # what the robot knows of its own turn
        if self.observation == "dict":
            turn.update({"interrupted": ((first["cut"] > 0) | (clar & (second["cut"] > 0))).astype(float),
                         "wasted": wasted / ((1.0 + c) * WASTED_WAIT_MAX_S), "precision": metrics[:, 9],
                         "clarification": c})
        self.t += 1
        obs, kappa = self._observe({"onset": last["obs_onset"], "pause": last["obs_mean_pause"], "rate": last["obs_rate"],
                                    "confidence": posterior.max(1), "speech": last["speech"], "turn": turn,
                                    "kappa_audio": last["kappa_audio"]})
        info = {name: metrics[:, k] for k, name in enumerate(METRIC_NAMES)}
        info.update({HARDWARE_METRIC: economy}, metrics=metrics, wasted_wait_s=wasted, overlap_s=overlap, clarification=clar,
                    interrupted=(first["cut"] > 0) | (clar & (second["cut"] > 0)),
                    response_gap_s=np.where(clar, second["gap"], first["gap"]), rapport=self.rapport.copy(),
                    kappa=kappa, item=t, patient_index=self.patient.copy(), action=a,
                    backchannels=bcs, good_backchannels=good, wear_cost=wear, crisis=crisis, possible_risk=possible)
        terminated = (self.t >= N_STEPS) | crisis
        if terminated.any():
            info.update(self._screening())
            info["episode_return"] = self.episode_return.copy()
        return obs, reward, terminated, info

    def _exchange(self, a: np.ndarray, x: int, mask: np.ndarray) -> dict:
        """One answer (x = 0) or clarification (x = 1) under the rule ``a``; rapport moves where ``mask``."""
        t, P, bank = self.t, self.P, self.bank
        n = self.n
        rows = np.arange(n)
        U, Z = self.U[rows, t, x], self.Z[rows, t, x]
        r = np.where(mask, pm.relax(self.rapport, P["baseline"]), self.rapport)
        open_ = pm.openness(r, P["disclosure"])
        p_vague, p_under = pm.disclosure_probabilities(open_, "answer" if x == 0 else "clarification")
        vague = U[:, U_VAGUE] < p_vague
        true = P["true_index"][rows, t]
        under = ~vague & (true > 0) & (U[:, U_UNDER] < p_under)
        reported = np.where(vague, 0, 1 + true - under)
        lam = pm.ELABORATIONS_PER_VERBOSITY * P["verbosity"]
        extra = (U[:, U_EXTRA] > np.exp(-lam)).astype(int) + (U[:, U_EXTRA] > np.exp(-lam) * (1 + lam))
        extra = np.minimum(extra, pm.MAX_ELABORATIONS if x == 0 else 1)
        digress = U[:, U_DIGRESS] < pm.DIGRESSION_PROBABILITY_PER_VERBOSITY * P["verbosity"]
        where = np.where(digress, np.where(U[:, U_WHERE] < 0.5, 1, 2), 0)
        hedged = (U[:, U_HEDGE] < pm.hedge_probability(open_)).astype(int)
        cell = answer_bank.cell_index(t, x, reported, hedged, extra * 3 + where)
        entry = np.minimum((U[:, U_ENTRY] * answer_bank.ENTRIES).astype(int), answer_bank.ENTRIES - 1)
        least, most = bank["least"][cell, entry].astype(int), bank["most"][cell, entry].astype(int)
        cdf = _poisson_cdf(np.maximum(P["units"], 1.0) - 1.0, pm.MAX_UNITS - 1)
        wanted = 1 + (U[:, U_UNITS, None] > cdf).sum(1)
        K = np.clip(wanted, least, most)
        syllables = bank["syllables"][cell, entry, K - 1].astype(float)
        sentence_end = bank["sentence_end"][cell, entry, K - 1]
        units = np.arange(pm.MAX_UNITS)[None, :] < K[:, None]
        pauses_on = np.arange(MAX_PAUSES)[None, :] < (K - 1)[:, None]
        rates = P["rate"][:, None] * np.exp(_JITTER_MU + _JITTER_SIGMA * Z[:, Z_RATE])
        dur = np.where(units, np.maximum(syllables / rates, pm.MIN_UNIT_S), 0.0)
        pauses = np.exp(P["pause_mu"][:, None] + P["pause_sigma"][:, None] * Z[:, Z_PAUSE])
        thinking = U[:, U_THINK] < P["p_think"][:, None]
        long = np.exp(P["long_mu"][:, None] + pm.THINK_SIGMA * Z[:, Z_LONG])
        pauses = np.where(pauses_on, np.where(thinking, np.maximum(long, pauses), pauses), 0.0)
        onset = np.exp(P["onset_mu"] + P["onset_sigma"] * Z[:, Z_ONSET])
        contrast, cue_sd = P["contrast"], P["cue_sd"]
        lo, hi = pm.END_CUE_RANGE
        end_cue = np.clip(0.5 + (lo + (hi - lo) * U[:, U_END_CUE] - 0.5) * contrast + cue_sd * Z[:, Z_END_CUE], 0, 1)
        lo, hi = pm.PAUSE_CUE_RANGE
        bonus = pm.SENTENCE_END_PAUSE_CUE_BONUS * (sentence_end[:, :MAX_PAUSES] & ~thinking)
        cues = np.clip(0.5 + (lo + (hi - lo) * U[:, U_PAUSE_CUE] + bonus - 0.5) * contrast[:, None]
                       + cue_sd[:, None] * Z[:, Z_CUE], 0, 1)

        if not self.prosody:
            cues = 0.5 + NO_PROSODY_CONTRAST * (cues - 0.5) + NO_PROSODY_NOISE_SD * Z[:, Z_NO_PROSODY][:, :MAX_PAUSES]
            end_cue = 0.5 + NO_PROSODY_CONTRAST * (end_cue - 0.5) + NO_PROSODY_NOISE_SD * Z[:, Z_NO_PROSODY][:, -1]
            cues, end_cue = np.clip(cues, 0, 1), np.clip(end_cue, 0, 1)

        # The turn (dialogue.turns.simulate_turn, vectorised over patients).
        threshold = CUE_THRESHOLD_AT_ZERO - CUE_THRESHOLD_SLOPE * a[:, 3]
        latency, max_wait, rate = a[:, 0] / 10.0, a[:, 1], a[:, 2]
        elapsed = onset.copy()
        bc = np.zeros(n)
        placed = np.zeros((n, MAX_PAUSES), bool)  # a backchannel started in pause k
        sound = np.zeros((n, MAX_PAUSES), bool)  # ... spaced from the last one and within the per-answer cap
        at_s = np.zeros((n, MAX_PAUSES))  # its start, from the end of the question
        resume_s = np.zeros((n, MAX_PAUSES))  # when the patient speaks again after pause k
        last_bc = np.full(n, -np.inf)
        cut = np.zeros(n, bool)
        heard = K.copy()
        overlap = np.zeros(n)
        gap = np.zeros(n)
        duration = np.zeros(n)
        for k in range(MAX_PAUSES):
            active = pauses_on[:, k] & ~cut
            if not active.any():
                break
            elapsed = elapsed + np.where(active, dur[:, k], 0.0)
            pause = pauses[:, k]
            place = active & (pause >= BACKCHANNEL_ELIGIBLE_S) & (U[:, U_BACKCHANNEL][:, k] < rate)
            at = elapsed + BACKCHANNEL_ONSET_S
            bc = bc + place
            spaced = (at - last_bc) >= BACKCHANNEL_MIN_GAP_S
            placed[:, k], sound[:, k], at_s[:, k] = place, spaced & (bc <= MAX_BACKCHANNELS_PER_ANSWER), at
            resume_s[:, k] = elapsed + pause
            last_bc = np.where(place, at, last_bc)
            decide = np.where(cues[:, k] >= threshold, 0.0, max_wait)
            now_cut = active & (decide < pause)
            start = decide + latency
            overlap = np.where(now_cut, np.minimum(OVERLAP_YIELD_S, dur[:, k + 1]), overlap)
            gap = np.where(now_cut, start, gap)
            duration = np.where(now_cut, elapsed + start, duration)
            heard = np.where(now_cut, k + 1, heard)
            cut = cut | now_cut
            elapsed = elapsed + np.where(active & ~now_cut, pause, 0.0)
        rows = np.arange(n)
        finished = ~cut
        elapsed = elapsed + np.where(finished, dur[rows, K - 1], 0.0)
        decide_end = np.where(end_cue >= threshold, 0.0, max_wait)
        gap = np.where(finished, decide_end + latency, gap)
        wasted = np.where(finished, decide_end, 0.0)
        duration = np.where(finished, elapsed + gap, duration)

        # A backchannel is well timed when it lands before the patient resumes: by the rule
        # (its motion takes BACKCHANNEL_LANDS_S), or as the physical twin measured it.
        lands = (pauses - BACKCHANNEL_ONSET_S) >= BACKCHANNEL_LANDS_S
        if self.landing is not None:
            lands = self.landing({"item": t, "exchange": x, "mask": mask, "onset_s": onset, "durations_s": dur,
                                  "pauses_s": pauses, "units": K, "interrupted": cut, "units_heard": heard,
                                  "response_gap_s": gap, "duration_s": duration, "backchannel_placed": placed,
                                  "backchannel_at_s": at_s, "resume_s": resume_s, "action": a, "rule_lands": lands,
                                  "cell": cell, "entry": entry, "overlap_s": overlap,
                                  "first_confidence": None if x == 0 else self._first_confidence})
        good = (placed & sound & lands).sum(1).astype(float)

        # The patient reacts (dialogue.patient.react_to_turn, the rule the text patient applies).
        if mask.any():
            state = {"preferred": self.preferred, "shown": self.shown}
            law = {"baseline": P["baseline"], "wary": P["wary"], **{k: P[k] for k in pm.RESPONSE_LAW}}
            self.rapport, state = pm.react_to_turn(r, cut, gap, good, bc, a[:, 4], state, law, mask)
            self.preferred, self.shown = state["preferred"], state["shown"]

        # What the robot heard: the bank's reading of the first `heard` units.
        posterior = bank["posterior"][cell, entry, K - 1, heard - 1]
        level = bank["level"][cell, entry, K - 1, heard - 1]
        heard_units = np.arange(pm.MAX_UNITS)[None, :] < heard[:, None]
        heard_pauses = np.arange(MAX_PAUSES)[None, :] < (heard - 1)[:, None]
        n_pauses = heard_pauses.sum(1)
        mean_pause = np.where(n_pauses > 0, (pauses * heard_pauses).sum(1) / np.maximum(n_pauses, 1), np.nan)
        speech_s = (dur * heard_units).sum(1)
        rate_heard = np.where(speech_s > 0, (syllables * heard_units).sum(1) / np.where(speech_s > 0, speech_s, 1),
                              np.nan)
        out = {"posterior": posterior, "level": level, "cut": cut.astype(float), "overlap": overlap,
               "wasted": wasted, "gap": gap, "bc": bc, "good": good, "duration": duration,
               "natural": onset + dur.sum(1) + pauses.sum(1), "onset": onset, "mean_pause": mean_pause,
               "rate": rate_heard, "kappa_audio": np.ones(n)}
        # What the observation reads of the answer's audio: the model's values, or what the robot's
        # ears made of the voiced answer where it has it (never the reward's, which reads the truth).
        out.update(obs_onset=onset.copy(), obs_mean_pause=mean_pause.copy(), obs_rate=rate_heard.copy())
        voiced = None
        if self.hear is not None and mask.any():
            sel = np.flatnonzero(mask)
            voiced = self.hear(self, sel, {"cell": cell[sel], "entry": entry[sel], "units": K[sel],
                                           "heard": heard[sel], "onset": onset[sel], "pauses": pauses[sel],
                                           "syllables": syllables[sel], "patient_rate": P["rate"][sel],
                                           "mean_pause_true": mean_pause[sel], "rate_true": rate_heard[sel],
                                           "exchange": x})
            if voiced is not None:  # what the robot's ears made of the voiced answer, where it has it
                keep = voiced["keep"]
                got = sel[keep]
                heard_onset = voiced["onset"][keep]  # no speech found: the model's onset stands
                out["obs_onset"][got] = np.where(np.isnan(heard_onset), out["obs_onset"][got], heard_onset)
                out["obs_mean_pause"][got] = voiced["mean_pause"][keep]
                out["obs_rate"][got] = voiced["rate"][keep]
                out["kappa_audio"][got] = voiced["kappa"][keep]
        if self.observation == "dict":
            speech = np.zeros((n, SPEECH_UNITS, 4))
            speech[:, :, 0] = np.where(heard_units, dur / SPEECH_DURATION_MAX_S, 0.0)
            after = np.concatenate([pauses, np.zeros((n, 1))], 1)
            speech[:, :, 1] = np.where(heard_units, after / SPEECH_PAUSE_MAX_S, 0.0)
            cue_at = np.concatenate([cues, np.zeros((n, 1))], 1)
            cue_at[rows, heard - 1] = np.where(cut, cues[rows, np.minimum(heard - 1, MAX_PAUSES - 1)], end_cue)
            speech[:, :, 1][rows, heard - 1] = 0.0
            speech[:, :, 2] = np.where(heard_units, cue_at, 0.0)
            speech[:, :, 3] = heard_units
            if voiced is not None and voiced["speech"] is not None:
                speech[sel[voiced["keep"]]] = voiced["speech"][voiced["keep"]]
            out["speech"] = np.clip(speech, 0.0, 1.0)
        else:
            out["speech"] = np.zeros((n, 1, 1))
        return out

    # -- observation ------------------------------------------------------------------------------

    def _observe(self, heard: dict, rows=None):
        """The observation of ``rows`` (default: every sub-environment) after what they heard."""
        rows = np.arange(self.n) if rows is None else rows
        # a step observes every row: read the patient table as it is; only a partial restart takes a subset
        P = self.P if rows.size == self.n else {k: v[rows] for k, v in self.P.items()}
        t, n = self.t[rows], rows.size
        o = self.O[rows, t]
        rapport = self.rapport[rows]
        self.last_pause[rows] = np.where(np.isnan(heard["pause"]), self.last_pause[rows], heard["pause"])
        last_pause = self.last_pause[rows]
        rate = np.where(np.isnan(heard["rate"]), P["rate"], heard["rate"])
        x = pr.turn_features(heard["onset"], last_pause, rate, heard["confidence"], t / N_STEPS, P["pitch_var"],
                             rapport, o[:, [O_PITCH, O_PROXY]])
        if not self.prosody:
            x[:, 6] = 0.0  # pitch variability is prosody
        dropped = self.D[rows, t] < self.p_episode
        for m, index in enumerate(MODALITIES.values()):
            x[:, list(index)] = np.where(dropped[:, m:m + 1], 0.0, x[:, list(index)])
        kappa = (~dropped).astype(np.float32)
        if "kappa_audio" in heard:  # the audio channel's own κ where speech was heard from a signal
            audio = list(MODALITIES).index("audio")
            kappa[:, audio] = np.where(dropped[:, audio], 0.0, heard["kappa_audio"])
        turn = heard.get("turn")
        x, kappa, dropped, seen = self._perceived(rows, P, rapport, o, x, kappa, dropped, turn)
        vector = np.clip(np.concatenate([x, self.w[rows]], 1), 0.0, 1.0).astype(np.float32)
        if self.observation == "vector":
            return vector, kappa
        speech = heard["speech"] if heard["speech"] is not None else np.zeros((n, SPEECH_UNITS, 4))
        windows = {"speech": speech, "face": seen["face"], "pose": seen["pose"]}
        for m, name in enumerate(("speech", "face", "pose")):
            windows[name] = np.where(dropped[:, m, None, None], 0.0, np.clip(windows[name], 0.0, 1.0))
        history = self._history(rows, x, dropped, turn)
        obs = {"vector": vector, **{k: v.astype(np.float32) for k, v in windows.items()}, "kappa": kappa,
               "history": history}
        return obs, kappa

    def _perceived(self, rows, P, rapport, o, x, kappa, dropped, turn):
        """The face and pose features of ``rows`` as the robot reads them from the window's frames:
        a perfect reader of the frame states (condition A), replaced where ``self.perceive`` reads
        them otherwise (``control.interview.perceived``; rows it leaves out keep A's). Returns (x,
        κ, dropped, the window's readings: ``face`` and ``pose`` windows among them)."""
        from control.interview.perceived import features_from, perceive_perfectly

        n = rows.size
        t = self.t[rows]
        face_z = o[:, O_FACE].reshape(n, WINDOW, 3)
        shift = rapport - P["baseline"]
        offered = np.full(n, 0.5) if turn is None else turn["action01"][:, 4]
        truth = {"au12": P["au12"][:, None] + pm.RAPPORT_SMILE_GAIN * shift[:, None] + P["au12_sd"][:, None] * face_z[:, :, 0],
                 "au04": P["au04"][:, None] + P["au04_sd"][:, None] * face_z[:, :, 1],
                 "share": pm.gaze_share(P["gaze"], rapport, P["baseline"], self.shown[rows]),
                 "speed": np.sqrt(P["head"])[:, None, None] * np.sqrt(np.array(pm.HEAD_AXIS_SHARE))
                 * np.abs(o[:, O_POSE].reshape(n, WINDOW, 3)),
                 "offered": offered,
                 "rest": np.stack([P["rest_yaw"], P["rest_pitch"], P["rest_roll"]], 1), "posture": P["posture"],
                 "rate": P["rate"], "pause": self.last_pause[rows], "blink": P["blink"],
                 "frame_u": self.F[rows, t]}
        out = perceive_perfectly(truth)
        other = None if self.perceive is None else self.perceive(self, rows, truth)
        if other is not None:
            keep = other["keep"]
            for key, value in out.items():
                value[keep] = other[key]
        x, kappa, dropped = x.copy(), kappa.copy(), dropped.copy()
        for column, value in features_from(out).items():
            x[:, column] = value
        face_m, pose_m = list(MODALITIES).index("face"), list(MODALITIES).index("pose")
        dropped[:, face_m] |= ~out["face_found"]
        dropped[:, pose_m] |= ~out["pose_found"]
        for m in (face_m, pose_m):
            columns = list(MODALITIES[list(MODALITIES)[m]])
            x[:, columns] = np.where(dropped[:, m:m + 1], 0.0, x[:, columns])
        kappa[:, face_m] = np.where(dropped[:, face_m], 0.0, out["kappa_face"])
        kappa[:, pose_m] = np.where(dropped[:, pose_m], 0.0, out["kappa_pose"])
        return x, kappa.astype(np.float32), dropped, out

    def _history(self, rows, x, dropped, turn) -> np.ndarray:
        """The ``history`` part of the dict observation (``spaces.HISTORY_NAMES``) after the turn
        ``turn`` (None: the greeting, which starts a new history). The immediacy estimates read
        only the perceived aversion share (x's gaze feature) and the immediacy the robot offered."""
        n = rows.size
        present = np.ones((n, 9), bool)
        for m, index in enumerate(MODALITIES.values()):
            for j in index:
                if j < 9:
                    present[:, j] = ~dropped[:, m]
        face = ~dropped[:, list(MODALITIES).index("face")]
        share = x[:, 4]
        if turn is None:
            for array in (self.h_last, self.h_sum, self.h_count, self.h_pairs, self.h_offered, self.h_share,
                          self.h_seen):
                array[rows] = 0.0
            values = np.concatenate([x[:, :9], np.zeros((n, 2))], 1)
            counted = np.concatenate([present, np.zeros((n, 2), bool)], 1)
            change = np.full(n, 0.5)
        else:
            offered = turn["action01"][:, 4]
            self.h_last[rows] = np.concatenate([turn["action01"], np.stack(
                [turn["interrupted"], turn["wasted"], turn["precision"], turn["clarification"]], 1)], 1)
            values = np.concatenate([x[:, :9], np.zeros((n, 1)), offered[:, None]], 1)
            counted = np.concatenate([present, np.zeros((n, 1), bool), np.ones((n, 1), bool)], 1)
            seen = face.astype(float)
            self.h_pairs[rows] += seen[:, None] * np.stack([np.ones(n), offered, share, offered ** 2, offered * share], 1)
            earlier_sum, earlier_count = self.h_sum[rows, 4], self.h_count[rows, 4]  # the earlier windows' shares
            change = np.where(face & (earlier_count > 0), 0.5 + share - earlier_sum / np.maximum(earlier_count, 1.0), 0.5)
            self.h_offered[rows] = np.concatenate([offered[:, None], self.h_offered[rows, :-1]], 1)
            self.h_share[rows] = np.concatenate([np.where(face, share, 0.0)[:, None], self.h_share[rows, :-1]], 1)
            self.h_seen[rows] = np.concatenate([face.astype(float)[:, None], self.h_seen[rows, :-1]], 1)
        self.h_sum[rows] += np.where(counted, values, 0.0)
        self.h_count[rows] += counted
        count = self.h_count[rows]
        means = np.where(count > 0, self.h_sum[rows] / np.maximum(count, 1.0), 0.0)
        history = np.concatenate([self.h_last[rows], (0.5 + reaction_slope(self.h_pairs[rows]))[:, None],
                                  change[:, None], means[:, :9], means[:, 10:11], self.h_offered[rows],
                                  self.h_share[rows], self.h_seen[rows]], 1)
        return np.clip(history, 0.0, 1.0).astype(np.float32)

    # -- what only the simulator knows ----------------------------------------------------------

    def best_immediacy(self) -> np.ndarray:
        """Per sub-environment, the immediacy (0..1) that suits its patient now, from the true
        response law: the most for a patient who returns immediacy, the preference (moved by
        rapport) for one who compensates. For privileged baselines and fits on training patients;
        no policy sees it."""
        now = np.clip(self.preferred + pm.PREFERENCE_RAPPORT_GAIN * (self.rapport - self.P["baseline"]), 0.0, 1.0)
        return np.where(self.P["reaction_slope"] < 0, 1.0, now)

    # -- screening outcome ------------------------------------------------------------------------

    def _screening(self) -> dict:
        return pr.screening(self.posteriors.argmax(2), self.t, self.P["phq8_total"], self.P["pclc_total"])


class BatchedInterviewEnv(VectorEnv):
    """``num_envs`` screening interviews stepped together (Gymnasium vector API, SAME_STEP autoreset).

    Arguments as ``AmecaInterviewEnv`` (split, preference, modality_dropout, cohort, n_patients,
    cohort_seed) plus ``observation`` ("vector" or "dict") and two ablation switches:
    ``drop_rapport_reward`` (TR: w's rapport weight set to 0, the rest renormalised) and
    ``prosody`` (PR off: turn-end cues lose most of their contrast and get noisier, pitch
    variability reads 0); ``hardware_weight`` (None: off; a share w_hw in [0, 1)) adds the
    hardware-economy metric (``hardware_economy``: the wear surrogate's life used by the item,
    ``infos["wear_cost"]``, 0.5 for a typical item) as the 11th metric, and the reward becomes
    ``(1 - w_hw) <w, m_10> + w_hw m_hw``; w_hw is fixed per environment and not observed (a
    policy is trained for one trade-off; ``ameca-sim tradeoff`` sweeps it). ``perception``
    ("A", "B-perfect", "B-noise" or "B'-noise"; ``control.interview.perceived``): how the face
    and pose features are read from the window's frames: A a perfect reader (B-perfect the same
    reader through the rendered conditions' hook), B-noise / B'-noise the perception-error model
    of the rendered head. ``reset(seed=s)``
    seeds sub-env i with ``s + i``; ``reset`` options: ``split``, ``modality_dropout``.

    ``infos`` holds arrays over sub-environments: every metric by name (and
    ``hardware_economy``, reported even when it is not rewarded), ``metrics`` (n, 10; 11 with
    ``hardware_weight``),
    ``wasted_wait_s``, ``overlap_s``, ``clarification``, ``interrupted``, ``response_gap_s``,
    ``rapport``, ``kappa`` (n, 3), ``action``, ``backchannels``, ``good_backchannels``; at the
    step that ends the episodes also ``final_obs``, ``episode_return`` and the screening
    outcome (``phq8_map_total``, ``phq8_true_total``, ``phq8_correct``, ... for ``pclc``).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 256, observation: str = "vector", split: str = "train",
                 preference="dirichlet", modality_dropout: float = 0.0, cohort: Cohort | None = None,
                 n_patients: int = 276, cohort_seed: int = 0, drop_rapport_reward: bool = False,
                 prosody: bool = True, hardware_weight: float | None = None, perception: str = "A"):
        cohort = cohort if cohort is not None else default_cohort(int(n_patients), int(cohort_seed))
        self.core = InterviewCore(num_envs, cohort, observation, split, preference, modality_dropout,
                                  drop_rapport_reward, prosody)
        self.core.hardware_weight = check_hardware_weight(hardware_weight)
        if check_perception(perception) != "A":
            from control.interview.perceived import hearer, perceiver

            self.core.perceive = perceiver(perception, first_only=False)
            self.core.hear = hearer(perception, first_only=False)
        self.num_envs = self.core.n
        self.single_observation_space = observation_space(observation)
        self.single_action_space = spaces.Box(ACTION_LOW.astype(np.float32), ACTION_HIGH.astype(np.float32),
                                              dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._options: dict = {}
        self._started = False

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            seeds = list(seed) if isinstance(seed, (list, tuple)) else [int(seed) + i for i in range(self.num_envs)]
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset: {len(seeds)} seeds for {self.num_envs} environments")
            self.core.seed(seeds)
        options = dict(options or {})
        unknown = set(options) - {"split", "modality_dropout"}
        if unknown:
            raise ValueError(f"reset: unknown option(s) {sorted(unknown)}; use 'split', 'modality_dropout'")
        self._options = options
        self._started = True
        return self.core.start(**options)

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminations, info = self.core.step(actions)
        if terminations.any():  # SAME_STEP autoreset of the sub-environments whose episode ended
            info["final_obs"] = obs
            info["_final_obs"] = terminations.copy()
            fresh, _ = self.core.start(**self._options, rows=terminations)
            if isinstance(obs, dict):
                obs = {k: v.copy() for k, v in obs.items()}
                for k in obs:
                    obs[k][terminations] = fresh[k]
            else:
                obs = obs.copy()
                obs[terminations] = fresh
        return obs, reward, terminations, np.zeros(self.num_envs, bool), info
