"""The event-level RL environment of DESIGN.md ("Decision problem"): one screening interview,
one item per step, the robot choosing a 5-D timing rule for each turn.

Every metric comes from what happened in the turn, played by the shared patient model
(``dialogue.patient.PatientAgent``), the turn-taking simulator (``dialogue.turns.simulate_turn``)
and the interpreter (``dialogue.interpreter.interpret``): interruptions, awkward waits, good or
bad backchannels and immediacy fit move the patient's latent rapport; rapport changes disclosure
(vague answers, under-reporting); vague or truncated answers lower the interpreter's confidence,
which triggers clarifications and, in the end, changes the screening outcome.

Importing this module registers ``AmecaInterview-v0`` with Gymnasium.
"""

from __future__ import annotations

import math
from functools import lru_cache

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from control import ENV_ID
from control.interview.batched import InterviewCore, check_hardware_weight, crisis_sentence
from control.interview.perceived import (
    FRAME_DRAWS,
    features_from,
    patient_blink_rate,
    patient_pose,
    perceive_perfectly,
)
from control.interview.problem import (
    GREETING_RATE_SD,
    GREETING_TIMING_SD,
    ITEMS,
    N_STEPS,
    check_p,
    check_preference,
    check_split,
    combine_posteriors,
    default_cohort,
    item_metrics,
    screening,
    screening_verdicts,
    turn_features,
)
from control.interview.spaces import FEATURE_NAMES, METRIC_NAMES, MODALITIES, WINDOW, observation_space  # noqa: F401
from dialogue.cohort import Cohort
from dialogue.instruments import PCLC, PHQ8, Item
from dialogue.interpreter import interpret
from dialogue.patient import (
    HEAD_AXIS_SHARE,
    RAPPORT_SMILE_GAIN,
    Answer,
    PatientAgent,
    count_syllables,
    offered_immediacy,
)
from dialogue.protocol import CLARIFY_S, needs_clarification
from dialogue.safety import most_severe
from dialogue.turns import (
    ACTION_HIGH,
    ACTION_LOW,
    OVERLAP_YIELD_S,
    TimingAction,
    simulate_turn,
)

ENGINES = ("fast", "text")


# What the metrics read from one exchange (control.interview.problem.item_metrics).
ITEM_KEYS = ("natural", "duration", "wasted", "gap", "onset", "overlap", "cut", "good", "bc", "level")


def _nested_screening(raw: dict, row: int) -> dict:
    """``control.interview.problem.screening``'s arrays, one row, as {instrument: verdict}
    (``dialogue.instruments.verdict``) with ``map_total`` and ``error``: no total, verdict or
    correctness where an instrument is incomplete (a crisis ended the screening)."""
    out = {}
    for name, entry in screening_verdicts(raw, row).items():
        entry["map_total"] = entry["total"]
        entry["error"] = None if entry["total"] is None else entry["total"] - entry["true_total"]
        out[name] = entry
    return out



@lru_cache(maxsize=1 << 16)
def _read(text: str, instrument: str, item: Item):
    """``interpret`` is a pure function of its arguments and answers reuse phrase banks: cache it."""
    return interpret(text, instrument, item)


class AmecaInterviewEnv(gym.Env):
    """A PHQ-8 + PCL-C screening interview with a simulated patient, one item per step.

    Each step plays one item at event level: the patient answers in speech units
    (``PatientAgent.answer``), the robot handles the turn with the step's timing rule
    (``simulate_turn``), the patient reacts (interruption, awkward wait beyond 1.5 s, good and bad
    backchannels, immediacy fit move its latent rapport), the interpreter reads the words the
    robot heard, and when its confidence is under 0.6 one clarification is asked (a second
    exchange under the same rule; its time counts and ``clarity`` drops to 0).

    Action space
        ``Box(low=[10, 3, 0.40, 0.00, 0.85], high=[24, 9, 0.85, 0.70, 1.15], (5,), float32)``:
        target response latency (deciseconds), maximum wait before intervening (s), backchannel
        rate, interruption tolerance, immediacy gain. Actions outside the box are clipped to it
        (the clipped action is ``info["action"]``); an action with a NaN or infinite entry, or
        of the wrong shape, raises ``ValueError``.

    Observation space
        ``Box(0, 1, (20,), float32)`` = ``[x_t ‖ w]``. ``x_t`` (``FEATURE_NAMES``), what a robot
        perceives after the turn, each mapped onto [0, 1] and clipped: onset latency of this
        answer (/3 s); mean pause between its heard units (/2 s; the last value is kept when the
        answer had no pause); speech rate ((sps - 2) / 4.5); affect, AU12 - AU04 of the
        patient's profile with the rapport-driven smile shift and noise ((a + 1) / 2); gaze
        aversion (profile share plus the rapport-driven part, noisy); head-motion energy
        ((log10 + 4) / 4, noisy); pitch variability (/6 st, noisy); interpreter confidence on
        the last answer; a rapport proxy (rapport + N(0, 0.08)); progress t/25. At ``reset`` the
        features are those of a greeting exchange: noisy draws around the patient's profile,
        confidence 0, progress 0. ``w``: the 10 preference weights (sum 1).

    Reward
        ``r_t = <w, m_t>`` with ``m_t`` the 10 metrics of ``METRIC_NAMES``, each in [0, 1]:

        * coverage: 1 when the item ends with a usable level (interpreter ``level`` not None), else 0.
        * rapport: the patient's latent rapport after the item.
        * balance: 1 - |E[level | posterior] - true level| / (scale range): severity read neither
          low (under-reporting, vague answers) nor high.
        * pace: min(1, T* / T), T = time from the end of the question to the robot's next words
          (plus the clarification exchange, if any), T* = the full answer (onset, all units and
          pauses) plus a comfortable 1 s gap.
        * wait_efficiency: 1 - wasted wait / max wait (mean over the item's exchanges).
        * latency_alignment: exp(-|gap - tau| / 0.75 s), gap the robot's response gap, tau the
          patient's own onset latency on that answer (floored at 0.2 s): partners converge on
          each other's timing, ~0.2-1 s in fluent talk, longer with slow speakers.
        * overlap_free: 1 - overlap / 0.6 s (the longest the patient talks over the robot).
        * clarity: 0 if a clarification had to be asked, else 1.
        * cut_consistency: share of the item's exchanges the robot did not interrupt mid-answer.
        * backchannel_precision: well-timed backchannels / all backchannels (1 when none).

    Episode end
        ``terminated`` after the 25th item (PHQ-8 items 1-8, then PCL-C items 1-17), or after the
        item in whose answer the patient voiced crisis-tier risk language (``dialogue.protocol``:
        no clarification is asked, the robot de-escalates, the session is handed over to a
        clinician and the screening ends; ``info["crisis"]`` is True and, in the fast engine,
        ``info["crisis_sentence"]`` holds what was said); never truncated. Possible-risk language
        (a wish to be dead, or a statement the detector is unsure of) sets
        ``info["possible_risk"]`` (fast engine: and ``info["possible_risk_sentence"]``): no
        clarification is asked for the rest of the episode, which goes on. The last ``info`` adds
        ``"screening"``: the PHQ-8 and PCL-C totals of the per-item most likely levels against
        the true totals and the screening decision (positive at PHQ-8 >= 10, PCL-C >= 44) against
        the truth, and whether each form is ``complete``.

    Engines
        ``engine="fast"`` (default): a batch of one of ``control.interview.batched.InterviewCore``, the
        numpy implementation of the same patient, turn and metric rules whose words come from
        the answer bank (``control.interview.answer_bank``); it equals sub-environment i of a
        ``BatchedInterviewEnv`` reset with the same seed, number for number. ``engine="text"``:
        the words pipeline described here, composing every answer (``PatientAgent``) and
        reading it (``interpret``); the two agree on average (``tests/control/test_batched.py``).

    Arguments
        observation: "vector" (default, the 20-D layout above) or "dict" (``control.interview.spaces``:
            the vector plus speech / face / pose windows and κ; fast engine only).
        split: "train" (default) or "heldout": which cohort patients are sampled.
        preference: "dirichlet" (default, w ~ Dirichlet(1) each episode), "fixed" (uniform
            0.1) or an array of 10 non-negative weights (normalised to sum 1).
        modality_dropout: p in [0, 1]; at each step each of audio / face / pose is dropped with
            probability p: its features are 0 and ``info["kappa"][modality]`` is 0 (1 otherwise).
        cohort: a ``Cohort`` to draw from (default ``generate_cohort(n_patients, cohort_seed)``).
        hardware_weight: None (default, the ten metrics above) or w_hw in [0, 1): an 11th metric,
            hardware economy (1 - 0.5 x the item's wear surrogate / a typical item's, clipped to
            [0, 1]), and ``r_t = (1 - w_hw) <w, m_t> + w_hw m_hw``; fast engine only.
        reset options: ``{"split": ..., "modality_dropout": ..., "patient_id": ...}`` override
        the arguments for that episode.

    ``info`` carries every metric by name, the metric vector, ``wasted_wait_s``, ``overlap_s``,
    ``clarification`` (bool), ``interrupted``, ``response_gap_s``, ``rapport``, ``kappa``,
    ``item`` and ``patient_id``. ``reset(seed=...)`` fully determines the episode: every draw
    comes from generators spawned from ``self.np_random``.
    """

    metadata = {"render_modes": []}

    def __init__(self, split: str = "train", preference="dirichlet", modality_dropout: float = 0.0,
                 cohort: Cohort | None = None, n_patients: int = 276, cohort_seed: int = 0,
                 engine: str = "fast", observation: str = "vector", hardware_weight: float | None = None) -> None:
        super().__init__()
        self.cohort = cohort if cohort is not None else default_cohort(int(n_patients), int(cohort_seed))
        self.split = check_split(split)
        self.modality_dropout = check_p(modality_dropout)
        self._preference = check_preference(preference)
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        self.engine = engine
        self.action_space = spaces.Box(ACTION_LOW.astype(np.float32), ACTION_HIGH.astype(np.float32), dtype=np.float32)
        self.observation_space = observation_space(observation)
        self.observation = observation
        self._core = None
        if engine == "fast":
            self._core = InterviewCore(1, self.cohort, observation, split, preference, modality_dropout)
            self._core.hardware_weight = check_hardware_weight(hardware_weight)
            self._core_seeded = False
        elif observation != "vector":
            raise ValueError("the text engine produces the vector observation only; use engine='fast' for 'dict'")
        elif hardware_weight is not None:
            raise ValueError("hardware_weight needs the wear surrogate of the fast engine; use engine='fast'")
        self._pools = {"train": self.cohort.train(), "heldout": self.cohort.heldout()}
        self.patient = None
        self.agent: PatientAgent | None = None
        self.t = 0

    # -- gymnasium API ---------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"split", "modality_dropout", "patient_id"}
        if unknown:
            raise ValueError(f"reset: unknown option(s) {sorted(unknown)}; use 'split', 'modality_dropout', 'patient_id'")
        if self._core is not None:
            return self._reset_fast(seed, options)
        split = check_split(options.get("split", self.split))
        self._p_drop = check_p(options.get("modality_dropout", self.modality_dropout))
        if "patient_id" in options:
            self.patient = self.cohort.get(options["patient_id"])
        else:
            pool = self._pools[split]
            if not pool:
                raise ValueError(f"the cohort has no {split} patients")
            self.patient = pool[int(self.np_random.integers(len(pool)))]
        patient_rng, self._turn_rng, self._obs_rng, self._drop_rng = self.np_random.spawn(4)
        self.agent = PatientAgent(self.patient, patient_rng)
        self._offered = 0.5  # no immediacy offered before the first item (the batched core's greeting)
        if isinstance(self._preference, str):
            self.w = (np.full(10, 0.1) if self._preference == "fixed"
                      else self.np_random.dirichlet(np.ones(10)))
        else:
            self.w = self._preference.copy()
        self.t = 0
        self._probing_stopped = False
        self._posteriors: list[np.ndarray] = []
        prof = self.patient.profile
        rng = self._obs_rng
        pauses = rng.lognormal(math.log(max(prof.pause_s, 1e-3)), GREETING_TIMING_SD)
        self._last_pause = float(pauses)
        greeting = {"onset": prof.onset_latency_s * rng.lognormal(0.0, GREETING_TIMING_SD), "pause": self._last_pause,
                    "rate": prof.speech_rate_sps * rng.lognormal(0.0, GREETING_RATE_SD), "confidence": 0.0}
        obs, kappa = self._observe(greeting)
        return obs, {"patient_id": self.patient.id, "kappa": kappa, "w": self.w.copy()}

    def step(self, action):
        if self.agent is None:
            raise RuntimeError("call reset() before step()")
        if self.t >= N_STEPS:
            raise RuntimeError("the episode has ended; call reset()")
        values = np.asarray(action, dtype=float)
        if values.shape != (5,):
            raise ValueError(f"an action is 5 numbers, got shape {values.shape}")
        if not np.all(np.isfinite(values)):
            raise ValueError(f"an action must be finite, got {values.tolist()}")
        if self._core is not None:
            return self._step_fast(values)
        rule = TimingAction.from_array(values)  # clips into the box
        item = ITEMS[self.t]
        instrument = PHQ8 if item.instrument == "phq8" else PCLC

        first = self._exchange(item, self.agent.answer(item), rule)
        # dialogue.protocol: on risk language probing stops; at the crisis tier the screening ends
        # after this item, at the possible-risk tier it goes on, flagged for clinician review
        crisis, possible = first["tier"] == "crisis", first["tier"] == "possible"
        self._probing_stopped = self._probing_stopped or crisis or possible
        clarification = bool(needs_clarification(first["confidence"], 0, self._probing_stopped))
        second = first
        if clarification:
            second = self._exchange(item, self.agent.clarify(item), rule)
            second["duration"] += CLARIFY_S[self.t]
        asked = np.array([clarification])
        posterior = combine_posteriors(first["posterior"][None], second["posterior"][None], asked)
        self._posteriors.append(posterior[0])
        last = second
        instrument = PHQ8 if item.instrument == "phq8" else PCLC
        row = {k: np.array([float(first[k])]) for k in ITEM_KEYS}, {k: np.array([float(second[k])]) for k in ITEM_KEYS}
        metrics, totals = item_metrics(*row, asked, np.array([self.agent.rapport]), posterior,
                                       np.array([first["true_level"] - instrument.min_level]),
                                       len(instrument.levels), np.array([rule.max_wait_s]), OVERLAP_YIELD_S)
        metrics = metrics[0]
        wasted, overlap = float(totals["wasted"][0]), float(totals["overlap"][0])
        reward = float(self.w @ metrics)
        self.t += 1
        obs, kappa = self._observe({"onset": last["onset"], "pause": last["mean_pause_s"],
                                    "rate": last["rate_sps"], "confidence": float(np.max(posterior))})
        terminated = self.t >= N_STEPS or crisis
        info = {name: float(v) for name, v in zip(METRIC_NAMES, metrics)}
        info.update(metrics=metrics, wasted_wait_s=wasted, overlap_s=overlap,
                    clarification=clarification, interrupted=bool(first["cut"] or (clarification and second["cut"])),
                    response_gap_s=float(last["gap"]), rapport=float(self.agent.rapport),
                    kappa=kappa, item=f"{item.instrument}:{item.number}", patient_id=self.patient.id,
                    action=rule.to_array(), crisis=crisis, possible_risk=possible)
        if terminated:
            info["screening"] = self._screening()
        return obs, reward, terminated, False, info

    # -- the fast engine: a batch of one (control.interview.batched) --------------------------------------

    def _reset_fast(self, seed, options: dict):
        core = self._core
        if seed is not None:
            core.seed([seed])
            self._core_seeded = True
        elif not self._core_seeded:
            core.seed([int(self.np_random.integers(2**63 - 1))])
            self._core_seeded = True
        index = None
        if "patient_id" in options:
            self.cohort.get(options["patient_id"])  # KeyError naming the unknown id
            index = core.table["index"][options["patient_id"]]
        obs, info = core.start(options.get("split"), options.get("modality_dropout"), index)
        self.patient = self.cohort.patients[int(core.patient[0])]
        self.agent, self.t, self.w = True, 0, core.w[0].copy()
        return self._first(obs), {"patient_id": self.patient.id, "kappa": self._kappa(info["kappa"][0]),
                                  "w": self.w.copy()}

    def _step_fast(self, values: np.ndarray):
        obs, reward, terminated, raw = self._core.step(values[None])
        terminated = bool(terminated[0])
        self.t += 1
        info = {name: float(raw[name][0]) for name in METRIC_NAMES}
        info.update(metrics=raw["metrics"][0].copy(), wasted_wait_s=float(raw["wasted_wait_s"][0]),
                    overlap_s=float(raw["overlap_s"][0]), clarification=bool(raw["clarification"][0]),
                    interrupted=bool(raw["interrupted"][0]), response_gap_s=float(raw["response_gap_s"][0]),
                    rapport=float(raw["rapport"][0]), kappa=self._kappa(raw["kappa"][0]),
                    item=f"{ITEMS[self.t - 1].instrument}:{ITEMS[self.t - 1].number}", patient_id=self.patient.id,
                    action=raw["action"][0].copy(), backchannels=int(raw["backchannels"][0]),
                    good_backchannels=int(raw["good_backchannels"][0]), wear_cost=float(raw["wear_cost"][0]),
                    hardware_economy=float(raw["hardware_economy"][0]), crisis=bool(raw["crisis"][0]),
                    possible_risk=bool(raw["possible_risk"][0]))
        if info["crisis"] or info["possible_risk"]:
            key = "crisis_sentence" if info["crisis"] else "possible_risk_sentence"
            info[key] = crisis_sentence(self._core.crisis_phrase[0, self.t - 1])
        if terminated:
            info["screening"] = _nested_screening(raw, 0)
        return self._first(obs), float(reward[0]), terminated, False, info

    @staticmethod
    def _first(obs):
        return {k: v[0] for k, v in obs.items()} if isinstance(obs, dict) else obs[0]

    @staticmethod
    def _kappa(row) -> dict:
        return {name: float(v) for name, v in zip(MODALITIES, row)}

    # -- one exchange -----------------------------------------------------------------------------

    def _exchange(self, item: Item, answer: Answer, rule: TimingAction) -> dict:
        durations = [u.duration_s for u in answer.units]
        turn = simulate_turn(answer.pauses_s, answer.pause_cues, answer.end_cue, durations,
                             answer.onset_latency_s, rule, self._turn_rng)
        self.agent.react_to_turn(turn, rule.immediacy_gain)
        self._offered = float(offered_immediacy(rule.immediacy_gain))
        heard_units = answer.units[:turn.units_heard]
        heard = " ".join(u.text for u in heard_units)
        reading = _read(heard, item.instrument, item)
        heard_pauses = answer.pauses_s[:max(turn.units_heard - 1, 0)]
        speech_s = sum(u.duration_s for u in heard_units)
        return {"posterior": np.asarray(reading.posterior, dtype=float), "confidence": reading.confidence,
                "level": -1 if reading.level is None else reading.level, "true_level": answer.true_level,
                "cut": turn.interrupted, "overlap": turn.overlap_s, "wasted": turn.wasted_wait_s,
                "gap": turn.response_gap_s, "bc": turn.backchannels, "good": turn.good_backchannels,
                "duration": turn.duration_s,
                "natural": answer.onset_latency_s + sum(durations) + sum(answer.pauses_s),
                "onset": answer.onset_latency_s,
                "mean_pause_s": float(np.mean(heard_pauses)) if heard_pauses else None,
                "rate_sps": sum(count_syllables(u.text) for u in heard_units) / speech_s if speech_s > 0 else None,
                # safety listens to the whole answer, overlap included (dialogue.protocol)
                "tier": most_severe(t for t in (answer.text, answer.risk_statement) if t).tier}

    # -- observation ------------------------------------------------------------------------------

    def _observe(self, heard: dict) -> tuple[np.ndarray, dict]:
        prof, agent, rng = self.patient.profile, self.agent, self._obs_rng
        if heard["pause"] is not None:
            self._last_pause = heard["pause"]
        rate = heard["rate"] if heard["rate"] is not None else prof.speech_rate_sps
        z = rng.standard_normal((1, 5))  # affect, gaze, head (now read from frames), pitch, proxy: the stream's layout
        x = turn_features(heard["onset"], self._last_pause, rate, heard["confidence"], self.t / N_STEPS,
                          prof.pitch_variability_st, np.array([agent.rapport]), z[:, 3:])
        x = x[0]
        seen = self._perceive(rng)
        for column, value in features_from(seen).items():
            x[column] = value[0]
        found = {"audio": True, "face": bool(seen["face_found"][0]), "pose": bool(seen["pose_found"][0])}
        reliability = {"audio": 1.0, "face": float(seen["kappa_face"][0]), "pose": float(seen["kappa_pose"][0])}
        drops = self._drop_rng.random(len(MODALITIES)) < self._p_drop
        kappa = {}
        for dropped, (name, index) in zip(drops, MODALITIES.items()):
            kappa[name] = 0.0 if dropped or not found[name] else reliability[name]
            if kappa[name] == 0.0:
                x[list(index)] = 0.0
        obs = np.concatenate([x, self.w]).astype(np.float32)
        return np.clip(obs, 0.0, 1.0), kappa

    def _perceive(self, rng: np.random.Generator) -> dict:
        """The window's face and pose features as condition A reads them: a perfect reader of the
        frame states (``control.interview.perceived``, the batched core's definition), the
        patient's gaze-aversion share its response to the robot's immediacy included."""
        prof, agent = self.patient.profile, self.agent
        shift = agent.rapport - agent.baseline_rapport
        z = rng.standard_normal((WINDOW, 5))
        index = self.cohort.patients.index(self.patient)
        rest, posture = patient_pose(index)
        truth = {"au12": (prof.au_mean["AU12"] + RAPPORT_SMILE_GAIN * shift + prof.au_sd["AU12"] * z[:, 0])[None],
                 "au04": (prof.au_mean["AU04"] + prof.au_sd["AU04"] * z[:, 1])[None],
                 "share": np.array([agent.gaze_aversion_share]),
                 "speed": (np.sqrt(max(prof.head_motion_energy, 0.0)) * np.sqrt(np.array(HEAD_AXIS_SHARE))
                           * np.abs(z[:, 2:5]))[None],
                 "offered": np.array([self._offered]), "rest": rest[None], "posture": np.array([posture]),
                 "rate": np.array([prof.speech_rate_sps]), "pause": np.array([self._last_pause]),
                 "blink": np.array([patient_blink_rate(index)]), "frame_u": rng.random((1, WINDOW, FRAME_DRAWS))}
        return perceive_perfectly(truth)

    # -- screening outcome ------------------------------------------------------------------------

    def _screening(self) -> dict:
        asked = len(self._posteriors)
        map_index = np.zeros((1, N_STEPS), int)
        map_index[0, :asked] = [int(np.argmax(p)) for p in self._posteriors]
        raw = screening(map_index, np.array([asked]), [self.patient.phq8_total], [self.patient.pclc_total])
        return _nested_screening(raw, 0)


def register() -> None:
    """Register ``AmecaInterview-v0`` once (importing ``control`` does it)."""
    if ENV_ID not in gym.envs.registry:
        gym.register(id=ENV_ID, entry_point="control.interview.env:AmecaInterviewEnv", max_episode_steps=None)


register()
