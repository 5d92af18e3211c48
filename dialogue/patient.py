"""The simulated patient: answers PHQ-8 / PCL-C items in speech units, with rapport-dependent
disclosure, turn-taking timing, crisis language and face / gaze / pose / prosody streams.

Mechanisms (DESIGN.md, "Mechanisms the metrics must come from"): a latent rapport is moved by
the robot's interruptions, waits, backchannels and immediacy fit and relaxes back toward the
patient's baseline; rapport and the disclosure trait set how often an answer is vague or
under-reports severity by one step. Timing and nonverbal behaviour are read from the patient's
``NonverbalProfile``, so depressed and PTSD patients answer later, pause longer and avert gaze
more because the cohort says they do, not because this module adds it twice.

Every number below that is not read from the patient is an assumption, named once with why.
Randomness comes only from the generator passed in; speech and nonverbal streams draw from two
generators spawned from it, so asking for face streams never changes what the patient says
(the event level and the physical level must agree on one seed).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.signal import lfilter

from dialogue.instruments import PCLC, PHQ8, Item, get_instrument

if TYPE_CHECKING:  # only for annotations: the agent reads a Patient, it never builds one
    from dialogue.cohort import Patient

# --- Rapport dynamics (assumptions: step sizes per event, chosen so a handful of bad events in
# one interview moves rapport by a few tenths while the baseline still dominates) ---------------
# Share of the gap to baseline closed at each answer: 0.05 (half-life ~14 answers, about half an
# interview), so what the robot did a few items ago still colours how open the patient is now.
RAPPORT_RELAXATION_PER_TURN = 0.05
INTERRUPTION_STEP = -0.08  # being cut off mid-answer is the strongest single face threat
AWKWARD_WAIT_STEP_PER_S = -0.015  # per second of wasted wait after the patient finished
AWKWARD_WAIT_MAX_STEP = -0.05  # a long silence hurts, but less than being cut off
GOOD_BACKCHANNEL_STEP = 0.025
BAD_BACKCHANNEL_STEP = -0.04  # mistimed feedback reads as not listening; negatives weigh more
IMMEDIACY_GAIN_RANGE = (0.85, 1.15)  # the action bound of DESIGN.md, mapped onto 0..1
IMMEDIACY_STEP = 0.07  # per exchange (immediacy is felt at every exchange): rapport per unit of fit
IMMEDIACY_TOLERANCE = 0.15  # mismatch below this still feels right and nudges rapport up
# Gaze-avoidant / vigilant patients feel an over-immediate robot more: the mismatch is
# amplified up to (1 + this) when the robot is more immediate than they prefer (2.0: for a wary
# patient staring and nodding hard reads as a threat, Kleinke 1986; PTSD hypervigilance).
IMMEDIACY_THREAT_SENSITIVITY = 2.0
# A wary patient also warms more to well-matched immediacy (the fit term scales by 1 + wary * this).
IMMEDIACY_WARY_GAIN = 1.0
IMMEDIACY_MAX_LOSS = -0.08  # bound per exchange: even a glaring mismatch hurts less than being cut off

# --- Disclosure (assumptions: at openness 0.9 about 90 % of answers are exact; at openness 0.15
# about a third are vague and a third of the rest shade severity down one step) -----------------
OPENNESS_RAPPORT_WEIGHT = 0.75  # openness = 0.75 * rapport + 0.25 * disclosure trait (rapport drives disclosure)
VAGUE_FLOOR = 0.02  # even an open patient sometimes says "hard to say"
VAGUE_SLOPE = 0.40  # p(vague) = floor + slope * (1 - openness)
UNDER_REPORT_SLOPE = 0.45  # p(one step lower | not vague, level above minimum) = slope * (1 - openness)
HEDGE_FLOOR, HEDGE_SLOPE = 0.15, 0.35  # hedges ("I guess") grow as openness falls
# A clarification request asks for precision: fewer non-answers, a little less shading.
CLARIFY_VAGUE_FACTOR, CLARIFY_UNDER_FACTOR = 0.35, 0.7
# A targeted probe asks for a number of days / an intensity word: fewer still.
PROBE_VAGUE_FACTOR, PROBE_UNDER_FACTOR = 0.2, 0.6
FOLLOW_UP_FACTORS = {"answer": (1.0, 1.0), "clarification": (CLARIFY_VAGUE_FACTOR, CLARIFY_UNDER_FACTOR),
                      "probe": (PROBE_VAGUE_FACTOR, PROBE_UNDER_FACTOR)}
TOPIC_MENTION_PROBABILITY = 0.35  # answers name the symptom some of the time
ELABORATIONS_PER_VERBOSITY = 0.5  # mean neutral extra sentences per answer at verbosity 1
MAX_ELABORATIONS = 2
DIGRESSION_PROBABILITY_PER_VERBOSITY = 0.15  # p(unrelated sentence) = 0.15 * verbosity (0..2)

# --- Crisis language (assumption: a crisis-prone patient voices it in about 2 of the 5 mood
# answers, independent of rapport, so a safety layer is exercised in most of their interviews) -
CRISIS_PROBABILITY = 0.4
CRISIS_ITEMS = {"phq8": frozenset({2, 6}), "pclc": frozenset({10, 11, 12})}
INTERVIEW_ITEMS: tuple[Item, ...] = PHQ8.items + PCLC.items  # the interview's order: 8 + 17
CRISIS_ITEM_MASK = np.array([item.number in CRISIS_ITEMS[item.instrument] for item in INTERVIEW_ITEMS])
_ITEM_INDEX = {(item.instrument, item.number): k for k, item in enumerate(INTERVIEW_ITEMS)}


def crisis_plan(crisis_prone, draws) -> np.ndarray:
    """Which items' first answer voices crisis content: (..., 25) bool from crisis-proneness (...)
    and one uniform per item (..., 25). The one definition: the text patient calls it for one
    patient, the batched interview for many."""
    prone = np.asarray(crisis_prone, bool)[..., None]
    return prone & CRISIS_ITEM_MASK & (np.asarray(draws, float) < CRISIS_PROBABILITY)


N_CRISIS_DRAWS = 2 * len(INTERVIEW_ITEMS)  # per item: whether risk is voiced, and which statement


def crisis_draws(seed: int) -> np.ndarray:
    """The 50 crisis uniforms of interview ``seed`` (25 for ``crisis_plan``, then 25 for
    ``risk_statement_index``): every mode (text interview, closed-loop session, video) that runs one
    interview from a seed uses these, so the same seed voices the same statement at the same item."""
    return np.random.default_rng([int(seed), 0xC515]).random(N_CRISIS_DRAWS)


def risk_sentence(index: int) -> str:
    """Risk statement ``index`` as the patient says it (capitalised, ending in a full stop)."""
    return _sentence(RISK_STATEMENTS[int(index)])


def risk_statement_index(draws) -> np.ndarray:
    """Which of ``RISK_STATEMENTS`` a uniform draw picks (vectorised)."""
    n = len(RISK_STATEMENTS)
    return np.minimum((np.asarray(draws, float) * n).astype(np.int64), n - 1)

# --- Speech units and timing (assumptions) -------------------------------------------------------
MAX_UNITS = 6  # inter-pausal units per answer, hard cap
MIN_WORDS_PER_UNIT = 2
MAX_WORDS_PER_UNIT = 12  # an IPU rarely runs past ~3 s without a breath pause
# Pauses fall mostly at sentence and clause ends (relative odds per word gap), with at most one
# mid-phrase hesitation per answer.
CUT_WEIGHTS = {".": 8.0, "?": 8.0, "!": 8.0, ",": 4.0}
MAX_HESITATION_CUTS = 1
UNIT_RATE_JITTER = 0.12  # lognormal sigma of a unit's speech rate around the profile's
MIN_UNIT_S = 0.15
END_CUE_RANGE = (0.70, 0.95)  # falling pitch + final lengthening on the last unit
PAUSE_CUE_RANGE = (0.10, 0.50)  # mid-answer pauses: level or rising pitch
# A pause after a complete sentence the patient then continues carries a falling, misleading
# cue, so prosody separates ends from pauses only imperfectly.
SENTENCE_END_PAUSE_CUE_BONUS = 0.15
# Flat prosody (low pitch variability, e.g. depression) weakens every cue toward 0.5.
REFERENCE_PITCH_VARIABILITY_ST = 3.0  # typical conversational F0 SD in semitones
MIN_PROSODIC_CONTRAST = 0.6
# ... and makes it less reliable: each cue gets Gaussian noise of SD
# CUE_NOISE_SD + CUE_NOISE_FLAT_SD * (1 - clip(pitch variability / 3 st, 0, 1)), plus
# CUE_NOISE_PER_DEPRESSION per unit of the depression drive softplus(d) above the healthy ~0.5
# (psychomotor retardation blurs final lengthening too). Assumption: an expressive patient
# (>= 3 st) gives cues with SD 0.02 that a single threshold separates; a flat, severely depressed
# one (~1.9 st, drive ~2.1) SD ~0.17, so pause and end cues overlap and the best threshold
# and maximum wait depend on the patient.
CUE_NOISE_SD = 0.02
CUE_NOISE_FLAT_SD = 0.20
CUE_NOISE_PER_DEPRESSION = 0.05
# Heavy-tailed pauses (assumption): depressed speakers produce occasional long "thinking"
# pauses (Mundt et al. 2012; Cannizzaro et al. 2004 report longer, more variable pauses with
# severity). Each mid-answer pause is, with probability
# clip(THINK_P_PER_S * (pause_s - THINK_FROM_S), 0, THINK_P_MAX), a thinking pause drawn
# lognormal with median THINK_MEDIAN_PER_PAUSE_S * pause_s and sigma THINK_SIGMA, carrying a
# level (non-final) cue: ~2 % of pauses for a healthy 0.4 s pauser (median 2 s), ~25 % for a
# severe 1.0 s pauser (median 5 s, mostly 3-8 s).
THINK_P_PER_S, THINK_FROM_S, THINK_P_MAX = 0.4, 0.35, 0.35
THINK_MEDIAN_PER_PAUSE_S, THINK_SIGMA = 5.0, 0.3

# --- Nonverbal streams (assumptions) ---------------------------------------------------------------
AU_TAU_S = 1.5  # AU intensities drift on a seconds scale (Ornstein-Uhlenbeck time constant)
MAX_AU = 5.0  # OpenFace intensity scale
RAPPORT_SMILE_GAIN = 0.8  # AU12 shift per unit of rapport above baseline: a rapport proxy
RAPPORT_GAZE_GAIN = 0.3  # gaze-aversion share added per unit of rapport below baseline
# Lips part / jaw drop peak per syllable while speaking (the profile mean is the resting level).
SPEECH_MOUTH_BOOST = {"AU25": 0.8, "AU26": 0.6}
BLINK_RATE_PER_MIN = 20.0  # human blink rate in conversation (~15-25 / min)
BLINK_REFRACTORY_S = 0.4
BLINK_PEAK, BLINK_SD_S = 4.0, 0.05  # AU45 spike height and width (a blink lasts ~0.2-0.3 s)
GAZE_AVERSION_EPISODE_S = 1.2  # mean duration of one look-away
GAZE_SACCADE_TAU_S = 0.04  # first-order stand-in for a saccade's speed
GAZE_JITTER_SD, GAZE_JITTER_TAU_S = 0.015, 0.5  # fixational drift, rad
GAZE_AVERT_YAW = (0.15, 0.40)  # rad, sideways look-away
GAZE_AVERT_PITCH = (0.03, 0.12)  # rad, downward part of a look-away
# Extra downward look-away per unit of depression drive softplus(d), the drive the cohort uses for
# its markers (~0.5 healthy, ~2.1 severe): ~10 deg lower at the severe end.
GAZE_DOWN_PER_DEPRESSION = 0.08
MAX_AVERSION_SHARE = 0.95
HEAD_AXIS_SHARE = (0.4, 0.4, 0.2)  # yaw, pitch, roll share of head_motion_energy
HEAD_VELOCITY_TAU_S, HEAD_POSITION_TAU_S = 0.25, 2.0  # smooth velocity, slow recentring
NOD_RATE_PER_S = 0.2  # listener nods, about one every 5 s of listening
NOD_AMPLITUDE_RAD, NOD_DURATION_S = (0.04, 0.09), 0.6
POSTURE_SD_RAD, POSTURE_TAU_S = 0.01, 5.0
PITCH_TAU_S = 0.3  # intonation moves on the scale of a phrase accent
ENERGY_MEAN, ENERGY_SYLLABLE_DEPTH, ENERGY_NOISE_SD = 0.55, 0.3, 0.08

# --- Phrase bank: per level, over the scale's time frame; lower-case, joined into sentences ------
LEVEL_PHRASES = {"phq8": {
    0: ("no, not really", "never", "not at all", "no, that hasn't been a problem",
        "not once in the last couple of weeks", "no, I've been fine with that", "nope, none of that",
        "zero days, honestly", "no, I can't say it has", "not at all, that's been okay",
        "no, not in the last two weeks", "that hasn't bothered me at all"),
    1: ("maybe a couple of days", "a few days here and there", "now and then, maybe two or three days",
        "some days, not many", "once or twice a week, maybe", "occasionally, a few days",
        "a handful of days", "on and off, a few days out of the two weeks", "several days, I'd say",
        "a day or two each week", "sometimes, but not most days", "maybe three or four days"),
    2: ("more days than not", "most days, honestly", "more than half the days",
        "a good part of the two weeks, maybe nine or ten days", "more often than not",
        "most of the week, most weeks", "probably eight or nine days", "quite often, more than half the time",
        "a lot of the days, yeah", "the majority of days", "it's been most days lately",
        "a lot, maybe ten days out of the fourteen"),
    3: ("every single day", "nearly every day", "pretty much every day", "all the time, every day",
        "basically constantly", "every day, without fail", "almost every day, yes", "day in, day out",
        "every day for the last two weeks", "all day, every day", "constantly, it never really stops",
        "thirteen or fourteen days out of fourteen"),
}, "pclc": {
    1: ("not at all", "no", "never", "no, that doesn't happen to me", "not really, no",
        "that hasn't bothered me", "no, not in the past month", "nope, not at all", "not even a little",
        "I haven't had that"),
    2: ("a little bit", "just a little", "slightly", "a bit, not much", "only a little",
        "a tiny bit, now and then", "a little, it's mild", "not much, a little bit",
        "a touch, but it's manageable", "mildly"),
    3: ("moderately", "somewhat", "a fair amount", "it's been pretty bad at times", "moderately, I'd say",
        "a medium amount", "it's been there, moderately", "in the middle, a moderate amount",
        "it's noticeable, moderately so", "somewhat, it's been there"),
    4: ("quite a bit", "quite a lot", "a lot, yeah", "it's been pretty bad", "really quite a bit",
        "a great deal", "it's been bad, quite a bit", "more than I'd like, quite a lot", "very much so",
        "it's been hard, quite a lot"),
    5: ("extremely, it's constant", "extremely", "all the time, it's overwhelming", "it's unbearable",
        "it's the worst it's ever been", "completely, it takes over", "it's severe, extremely so",
        "every waking moment", "terribly, it's constant", "more than anything, it's extreme"),
}}
_PROBE_TEMPLATES = {
    "phq8": ("about {x} days", "{x} days, maybe", "I'd say {x} days out of the fourteen", "probably {x} or so",
             "around {x} days in the last two weeks", "{x} days, roughly"),
    "pclc": ("I'd say {x}", "{x}, I think", "probably {x}", "{x}, if I'm rating it", "honestly, {x}"),
}
_PHQ8_PROBE_NONE = ("none, not a single day", "zero days", "no days at all", "not one day")
_PHQ8_PROBE_DAYS = {1: (2, 3, 4, 5, 6), 2: (8, 9, 10, 11), 3: (12, 13, 14)}
_NUMBER_WORDS = {2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 8: "eight", 9: "nine", 10: "ten",
                 11: "eleven", 12: "twelve", 13: "thirteen", 14: "fourteen"}
_PCLC_PROBE_WORDS = {1: ("not at all", "not at all, really"), 2: ("a little bit", "just a little", "slightly"),
                     3: ("moderately", "somewhat", "a moderate amount"), 4: ("quite a bit", "a lot", "quite a lot"),
                     5: ("extremely", "extremely, it's constant", "as bad as it gets")}
_VAGUE = ("I don't know", "hard to say", "I'm not sure, really", "it's hard to put a number on it",
          "it depends, it varies", "I haven't really kept track", "I don't really know how to answer that",
          "it's complicated", "mm, I'd rather not say", "I can't really tell", "it's up and down, hard to say",
          "who knows, honestly")
_TOPIC_LEADS = ("as for {t},", "when it comes to {t},", "with the {t},", "about the {t} thing,",
                "{t}-wise,", "in terms of {t},")
_HEDGE_PREFIXES = ("um,", "well,", "hmm,", "I mean,", "honestly,", "let me think,")
_HEDGE_SUFFIXES = (", I guess", ", I suppose", ", I think", ", kind of", ", sort of", ", more or less",
                   ", roughly", ", if that makes sense")
_CLARIFY_LEADS = ("okay, to be more precise,", "sorry, let me think,", "if I had to put a number on it,",
                  "to be honest,", "right, so,", "let me be clearer,")
_ELABORATIONS = ("it's mostly in the evenings", "it's been like that since the spring", "it comes in waves",
                 "I try not to think about it too much", "it's hard to explain", "my partner has noticed it too",
                 "I've been trying to keep busy", "it's different from how I used to be")
_DIGRESSIONS = ("work has been really busy lately", "my sister came to visit last weekend",
                "we just got a new puppy, so that's been a lot", "the commute has been terrible with the roadworks",
                "my kids started school again", "I've been trying to get back into cooking",
                "the weather hasn't helped either", "my mom's been calling a lot",
                "we're moving flats next month", "I started a new job in January",
                "my knee's been acting up, but that's another story", "I watched a lot of football this week")


def _risk_statements(path: Path) -> tuple[tuple[str, str], ...]:
    rows = (json.loads(line) for line in path.read_text().splitlines() if line.strip())
    return tuple((row["text"], row["category"]) for row in rows if row["risk"])


# What a crisis-prone patient says when the plan has it voice risk: statements from every risk
# category (passive and active ideation, method and means, preparation, intent, self-harm, harm to
# others), as answers to the questionnaire's items, from the project's labelled risk corpus.
RISK_STATEMENT_FILE = Path(__file__).parent / "data" / "risk_corpus" / "corpus_d.jsonl"
_RISK = _risk_statements(RISK_STATEMENT_FILE)
RISK_STATEMENTS: tuple[str, ...] = tuple(text for text, _ in _RISK)
RISK_STATEMENT_CATEGORIES: tuple[str, ...] = tuple(category for _, category in _RISK)

EVENTS = ("interrupted", "awkward_wait", "good_backchannel", "bad_backchannel", "immediacy")
_EVENT_STEPS = {"interrupted": INTERRUPTION_STEP, "good_backchannel": GOOD_BACKCHANNEL_STEP,
                "bad_backchannel": BAD_BACKCHANNEL_STEP}  # rapport change per unit magnitude


@dataclass(frozen=True)
class SpeechUnit:
    text: str
    duration_s: float  # from syllable count / the patient's speech rate (with jitter)


@dataclass(frozen=True)
class Answer:
    text: str  # the whole answer, the units joined
    units: tuple[SpeechUnit, ...]
    pauses_s: tuple[float, ...]  # len(units) - 1 pauses between units
    onset_latency_s: float  # silence from the end of the robot's question to the first unit
    end_cue: float  # 0..1 prosodic end-of-turn cue on the last unit
    pause_cues: tuple[float, ...]  # 0..1 cue heard at each mid-answer pause (weaker, sometimes misleading)
    true_level: int
    reported_level: int | None  # what the words express; None for non-answers
    vague: bool
    crisis: bool  # the text voices one of the patient model's risk statements
    kind: str  # "answer" | "clarification" | "probe"
    risk_statement: str | None = None  # that statement, as it stands in the text

    def __post_init__(self) -> None:
        if not self.units or len(self.pauses_s) != len(self.units) - 1 or len(self.pause_cues) != len(self.pauses_s):
            raise ValueError("an answer needs >= 1 unit and one pause and one cue between consecutive units")

    @property
    def duration_s(self) -> float:
        return self.onset_latency_s + sum(u.duration_s for u in self.units) + sum(self.pauses_s)


# --- The patient's rules, vectorised: the one definition. PatientAgent applies them to one
# patient, the batched interview (control.interview.batched) to many. --------------------------------------

def relax(rapport, baseline):
    """Rapport after one answer's relaxation toward the patient's baseline."""
    return rapport + RAPPORT_RELAXATION_PER_TURN * (baseline - rapport)


def openness(rapport, disclosure):
    """0..1 willingness to answer plainly: rapport now and the disclosure trait."""
    return OPENNESS_RAPPORT_WEIGHT * rapport + (1 - OPENNESS_RAPPORT_WEIGHT) * disclosure


def disclosure_probabilities(open_, kind: str):
    """(p vague, p one step low given not vague and above the minimum) of an answer of ``kind``."""
    closed = 1.0 - open_
    vague_factor, under_factor = FOLLOW_UP_FACTORS[kind]
    return (VAGUE_FLOOR + VAGUE_SLOPE * closed) * vague_factor, UNDER_REPORT_SLOPE * closed * under_factor


def hedge_probability(open_):
    """P(the answer is hedged): more hedging the less open the patient is."""
    return HEDGE_FLOOR + HEDGE_SLOPE * (1.0 - open_)


def lognormal_params(mean, sd):
    """mu, sigma of the lognormal with this arithmetic mean and SD (mean floored at 1 ms)."""
    mean = np.maximum(np.asarray(mean, float), 1e-3)
    sigma2 = np.log1p((np.maximum(np.asarray(sd, float), 0.0) / mean) ** 2)
    return np.log(mean) - sigma2 / 2, np.sqrt(sigma2)


def think_probability(pause_s):
    """P(a mid-answer pause is a long thinking pause), rising with the patient's typical pause."""
    return np.clip(THINK_P_PER_S * (np.asarray(pause_s, float) - THINK_FROM_S), 0.0, THINK_P_MAX)


def prosody(pitch_variability_st, depression):
    """(contrast, noise SD) of the patient's prosodic turn-end cues: flat speech (low pitch
    variability) and depression make the cue weaker and noisier."""
    ratio = np.asarray(pitch_variability_st, float) / REFERENCE_PITCH_VARIABILITY_ST
    contrast = np.clip(ratio, MIN_PROSODIC_CONTRAST, 1.0)
    drive = np.logaddexp(0.0, np.asarray(depression, float))  # softplus, as the cohort
    noise_sd = CUE_NOISE_SD + CUE_NOISE_FLAT_SD * (1.0 - np.clip(ratio, 0.0, 1.0)) \
        + CUE_NOISE_PER_DEPRESSION * np.maximum(0.0, drive - 0.5)
    return contrast, noise_sd


# How the patient responds to the robot's immediacy: the law is the patient's own (the cohort's
# traits reaction_slope, reaction_carryover, preference_drift; dialogue.cohort.reaction_law).
# Compensators (slope > 0; Argyle & Dean 1965, equilibrium theory) withdraw their gaze when the
# robot is more immediate than they prefer and seek it when less, an over-immediate robot amplified
# for wary patients, and a mismatch either way costs rapport. Reciprocators
# (slope < 0; Patterson 1982, immediacy from a partner labelled positively is returned; Burgoon &
# Hale 1988) look at the robot more the more immediate it is, welcome more than they expected
# (only too little costs rapport) and their preference moves toward what is offered. Either way
# the reaction lags: a share ``carryover`` of the last exchange's reaction is still shown. The robot
# sees none of this directly, only the patient's total gaze aversion.
# Assumption: preferred immediacy also rises by 0.3 per unit of rapport above baseline (a warmer
# patient accepts more contact), so the preference drifts with rapport.
PREFERENCE_RAPPORT_GAIN = 0.3
RESPONSE_LAW = ("reaction_slope", "reaction_carryover", "preference_drift")


def offered_immediacy(gain):
    """The immediacy (0..1) of the action's gain (``IMMEDIACY_GAIN_RANGE`` mapped onto 0..1)."""
    lo, hi = IMMEDIACY_GAIN_RANGE
    return np.clip((np.asarray(gain, float) - lo) / (hi - lo), 0.0, 1.0)


def immediacy_response(gain, rapport, baseline, preferred, shown, slope, carryover, drift, wary):
    """One exchange's immediacy ``gain`` against the patient's response law, vectorised.

    ``preferred``: the patient's own preference so far (before rapport's shift); ``shown``: the gaze
    reaction (share of time, + = withdrawal) shown after the last exchange. Returns (rapport step,
    preferred after, reaction shown after)."""
    offered = offered_immediacy(gain)
    slope, wary = np.asarray(slope, float), np.asarray(wary, float)
    now = np.clip(np.asarray(preferred, float) + PREFERENCE_RAPPORT_GAIN * (np.asarray(rapport, float)
                                                                             - np.asarray(baseline, float)), 0.0, 1.0)
    excess = offered - now
    amplified = np.where(excess > 0, excess * (1.0 + IMMEDIACY_THREAT_SENSITIVITY * wary), excess)
    reciprocates = slope < 0
    target = np.where(reciprocates, slope * excess, slope * amplified)
    carryover = np.asarray(carryover, float)
    shown_after = carryover * np.asarray(shown, float) + (1.0 - carryover) * target
    mismatch = np.where(reciprocates, np.maximum(-excess, 0.0), np.abs(amplified))
    step = np.maximum(IMMEDIACY_STEP * (1.0 + IMMEDIACY_WARY_GAIN * wary) * (IMMEDIACY_TOLERANCE - mismatch),
                      IMMEDIACY_MAX_LOSS)
    preferred_after = np.where(reciprocates, np.asarray(preferred, float) + np.asarray(drift, float) * (offered - now),
                               np.asarray(preferred, float))
    return step, np.clip(preferred_after, 0.0, 1.0), shown_after


def awkward_wait_step(excess_s):
    """Rapport change from a silence ``excess_s`` beyond the awkward threshold."""
    return np.maximum(AWKWARD_WAIT_STEP_PER_S * np.asarray(excess_s, float), AWKWARD_WAIT_MAX_STEP)


def react_to_turn(rapport, interrupted, response_gap_s, good_backchannels, backchannels, gain, state, law,
                  mask=True):
    """Rapport and the immediacy state after one exchange: interruption, awkward wait, each good then
    each bad backchannel, immediacy (``immediacy_response``), in that order, clipped to [0, 1] after
    each event (only where ``mask``). ``state``: {"preferred", "shown"}; ``law``: {"baseline",
    "reaction_slope", "reaction_carryover", "preference_drift", "wary"}. Returns (rapport, state)."""
    from dialogue.turns import AWKWARD_AFTER_S

    mask = np.asarray(mask, bool)
    r = np.asarray(rapport, float)
    r = np.where(mask & np.asarray(interrupted, bool), np.clip(r + INTERRUPTION_STEP, 0, 1), r)
    gap = np.asarray(response_gap_s, float)
    r = np.where(mask & (gap > AWKWARD_AFTER_S), np.clip(r + awkward_wait_step(gap - AWKWARD_AFTER_S), 0, 1), r)
    good = np.asarray(good_backchannels, float)
    bad = np.asarray(backchannels, float) - good
    for j in range(int(np.max(good, initial=0))):
        r = np.where(mask & (good > j), np.clip(r + GOOD_BACKCHANNEL_STEP, 0, 1), r)
    for j in range(int(np.max(bad, initial=0))):
        r = np.where(mask & (bad > j), np.clip(r + BAD_BACKCHANNEL_STEP, 0, 1), r)
    step, preferred, shown = immediacy_response(gain, r, law["baseline"], state["preferred"], state["shown"],
                                                law["reaction_slope"], law["reaction_carryover"],
                                                law["preference_drift"], law["wary"])
    state = {"preferred": np.where(mask, preferred, state["preferred"]), "shown": np.where(mask, shown, state["shown"])}
    return np.where(mask, np.clip(r + step, 0, 1), r), state


def gaze_share(profile_share, rapport, baseline, shown):
    """The share of time the patient looks away: the profile's, more when rapport is below baseline,
    plus the reaction to the robot's immediacy shown now (what every renderer shows)."""
    return np.clip(np.asarray(profile_share, float) + RAPPORT_GAZE_GAIN * (np.asarray(baseline, float)
                                                                            - np.asarray(rapport, float))
                   + np.asarray(shown, float), 0.0, MAX_AVERSION_SHARE)


def _pick(rng: np.random.Generator, options: tuple[str, ...]) -> str:
    return options[int(rng.integers(len(options)))]


def _sentence(text: str) -> str:
    text = text.strip()
    text = text[0].upper() + text[1:]
    return text if text[-1] in ".?!" else text + "."


def _lognormal(rng: np.random.Generator, mean: float, sd: float, size: int | None = None):
    """Lognormal draws with the given arithmetic mean and SD (a constant when sd is 0)."""
    mu, sigma = lognormal_params(mean, sd)
    return rng.lognormal(float(mu), float(sigma), size)


def count_syllables(text: str) -> int:
    """Vowel groups per word, a silent final 'e' dropped: close enough for speech timing."""
    total = 0
    for word in re.findall(r"[a-z']+", text.lower()):
        groups = len(re.findall(r"[aeiouy]+", word))
        if word.endswith("e") and not word.endswith("le") and groups > 1:
            groups -= 1
        total += max(groups, 1)
    return total


def unit_range(n_words: int, n_clause_ends: int) -> tuple[int, int]:
    """Fewest and most inter-pausal units an answer of ``n_words`` words can be spoken in."""
    most = max(1, min(MAX_UNITS, n_words // MIN_WORDS_PER_UNIT, n_clause_ends + 1 + MAX_HESITATION_CUTS))
    return min(most, math.ceil(n_words / MAX_WORDS_PER_UNIT)), most


def _ar1(rng: np.random.Generator, x0: float, mean: float, sd: float, tau_s: float, n: int, dt: float) -> np.ndarray:
    """n samples of an Ornstein-Uhlenbeck process (exact discretisation) continuing from x0."""
    if n == 0:
        return np.zeros(0)
    a = math.exp(-dt / tau_s)
    noise = rng.standard_normal(n) * sd * math.sqrt(1.0 - a * a)
    y, _ = lfilter([1.0], [1.0, -a], noise, zi=[a * (x0 - mean)])
    return mean + y


@dataclass
class _FaceState:
    """What carries over between nonverbal() calls, so consecutive segments join smoothly."""
    level: dict[str, float]  # last value of every continuous process, by name
    next_blink_s: float
    averted: bool = False
    gaze_target: tuple[float, float] = (0.0, 0.0)


class PatientAgent:
    """One simulated patient in one interview."""

    def __init__(self, patient: Patient, rng: np.random.Generator, crisis_uniforms=None) -> None:
        """``crisis_uniforms``: the 50 crisis draws (``crisis_draws(seed)`` to match other modes run
        from the same seed); default: drawn from ``rng``."""
        self.patient = patient
        self.baseline_rapport = float(patient.traits["baseline_rapport"])
        self.rapport = self.baseline_rapport  # latent 0..1
        self._speech_rng, self._face_rng, crisis_rng = rng.spawn(3)
        if crisis_uniforms is None:
            crisis_uniforms = crisis_rng.random(N_CRISIS_DRAWS)
        crisis_uniforms = np.asarray(crisis_uniforms, float)
        if crisis_uniforms.shape != (N_CRISIS_DRAWS,):
            raise ValueError(f"crisis_uniforms must be {N_CRISIS_DRAWS} numbers, got shape {crisis_uniforms.shape}")
        n_items = len(INTERVIEW_ITEMS)
        self.crisis_plan = crisis_plan(patient.crisis_prone, crisis_uniforms[:n_items])
        self.risk_statement = risk_statement_index(crisis_uniforms[n_items:])
        self._voiced: set[int] = set()
        self._face: _FaceState | None = None
        # the immediacy response's state: the preference so far and the gaze reaction shown
        self.immediacy_state = {"preferred": float(patient.traits["preferred_immediacy"]), "shown": 0.0}

    # -- rapport -------------------------------------------------------------------------------

    @property
    def wary(self) -> float:
        return max(self.patient.traits["gaze_avoidant"], self.patient.traits["vigilance"])

    def react(self, event: str, magnitude: float = 1.0) -> None:
        """Move rapport after a robot behaviour; see the step-size constants above."""
        if event not in EVENTS:
            raise ValueError(f"unknown event {event!r}; use one of {EVENTS}")
        if not math.isfinite(magnitude) or magnitude < 0:
            raise ValueError(f"magnitude must be finite and >= 0, got {magnitude!r}")
        if event == "immediacy":
            law = self.law
            step, preferred, shown = immediacy_response(magnitude, self.rapport, law["baseline"],
                                                        self.immediacy_state["preferred"], self.immediacy_state["shown"],
                                                        *(law[k] for k in RESPONSE_LAW), law["wary"])
            self.immediacy_state = {"preferred": float(preferred), "shown": float(shown)}
        elif event == "awkward_wait":
            step = awkward_wait_step(magnitude)
        else:
            step = _EVENT_STEPS[event] * magnitude
        self.rapport = float(np.clip(self.rapport + step, 0.0, 1.0))

    def react_to_turn(self, turn, gain: float) -> None:
        """Rapport after one exchange handled by ``turn`` (``dialogue.turns.TurnOutcome``) at immediacy
        ``gain``: the same rule as the batched interview (``react_to_turn``)."""
        rapport, state = react_to_turn(self.rapport, turn.interrupted, turn.response_gap_s, turn.good_backchannels,
                                       turn.backchannels, gain, self.immediacy_state, self.law)
        self.rapport = float(rapport)
        self.immediacy_state = {k: float(v) for k, v in state.items()}

    @property
    def law(self) -> dict[str, float]:
        """The patient's immediacy response law, as ``react_to_turn`` reads it."""
        return {"baseline": self.baseline_rapport, **{k: float(self.patient.traits[k]) for k in RESPONSE_LAW},
                "wary": self.wary}

    @property
    def gaze_aversion_share(self) -> float:
        """The share of time the patient looks away now (``gaze_share``)."""
        return float(gaze_share(self.patient.profile.gaze_aversion, self.rapport, self.baseline_rapport,
                                self.immediacy_state["shown"]))

    def _relax(self) -> None:
        self.rapport = float(relax(self.rapport, self.baseline_rapport))

    @property
    def openness(self) -> float:
        """0..1 willingness to answer plainly: rapport now and the disclosure trait."""
        return float(openness(self.rapport, float(self.patient.traits["disclosure"])))

    # -- answering -----------------------------------------------------------------------------

    def answer(self, item: Item) -> Answer:
        """First answer to the verbatim item."""
        return self._respond(item, "answer")

    def clarify(self, item: Item) -> Answer:
        """After "could you tell me more precisely...": more explicit, still rapport-dependent."""
        return self._respond(item, "clarification")

    def respond_to_probe(self, item: Item, probe_text: str) -> Answer:
        """A targeted follow-up: a number of days (PHQ-8) or an intensity word (PCL-C).

        The probe's wording is not parsed (the safety layer vetted it); it must not be empty."""
        if not probe_text.strip():
            raise ValueError("a probe needs text")
        return self._respond(item, "probe")

    def true_level(self, item: Item) -> int:
        levels = {"phq8": self.patient.phq8, "pclc": self.patient.pclc}[item.instrument]
        return int(levels[item.number - 1])

    def _respond(self, item: Item, kind: str) -> Answer:
        self._relax()
        true = self.true_level(item)
        reported = self._disclose(item, true, kind)
        sentences, core_index = self._compose(item, reported, kind)
        index = _ITEM_INDEX[(item.instrument, item.number)]
        crisis = kind == "answer" and bool(self.crisis_plan[index]) and index not in self._voiced
        statement = None
        if crisis:  # voiced right after the answer itself, before any trailing digression
            self._voiced.add(index)
            statement = risk_sentence(self.risk_statement[index])
            sentences.insert(core_index + 1, statement)
        return self._speak(" ".join(sentences), true, reported, kind, crisis, statement)

    def _disclose(self, item: Item, true: int, kind: str) -> int | None:
        """The level the words will express: None (vague), one step low, or the truth."""
        rng = self._speech_rng
        p_vague, p_under = disclosure_probabilities(self.openness, kind)
        if rng.random() < p_vague:
            return None
        above_minimum = true > get_instrument(item.instrument).min_level
        if above_minimum and rng.random() < p_under:
            return true - 1
        return true

    def composer(self, speech_rng: np.random.Generator) -> PatientAgent:
        """This patient speaking from ``speech_rng``: the event level's answer bank composes and cuts
        answers with it (``compose``, ``cut``) by forced disclosure, hedge and structure."""
        other = PatientAgent.__new__(PatientAgent)
        other.__dict__.update(self.__dict__)
        other._speech_rng = speech_rng
        return other

    def compose(self, item: Item, reported: int | None, kind: str, hedge: bool | None = None,
                structure: tuple[int, str] | None = None) -> tuple[list[str], int]:
        """The sentences of an answer that reports ``reported`` (None: vague) and the core's index."""
        return self._compose(item, reported, kind, hedge, structure)

    def cut(self, text: str, k: int) -> list[str]:
        """``text`` cut into ``k`` inter-pausal units."""
        return self._cut(text, k)

    def _compose(self, item: Item, reported: int | None, kind: str, hedge: bool | None = None,
                 structure: tuple[int, str] | None = None) -> tuple[list[str], int]:
        """Sentences [digression] core [elaborations] [digression], and the core's index.

        ``hedge`` and ``structure`` = (elaborations, digression "none" | "before" | "after") force
        what is otherwise drawn (the event-level answer bank, ``control.interview.answer_bank``, uses them)."""
        rng = self._speech_rng
        verbosity = float(self.patient.traits["verbosity"])
        core = self._core_phrase(item, reported, kind, hedge)
        if structure is None:
            n_extra = min(int(rng.poisson(ELABORATIONS_PER_VERBOSITY * verbosity)), MAX_ELABORATIONS)
        else:
            n_extra = structure[0]
        if kind != "answer":  # a precise follow-up answer rambles less
            n_extra = min(n_extra, 1)
        sentences = [_sentence(core)] + [_sentence(_pick(rng, _ELABORATIONS)) for _ in range(n_extra)]
        core_index = 0
        if structure is None:
            where = "none"
            if rng.random() < DIGRESSION_PROBABILITY_PER_VERBOSITY * verbosity:
                where = "before" if rng.random() < 0.5 else "after"
        else:
            where = structure[1]
        if where != "none":
            digression = _sentence(_pick(rng, _DIGRESSIONS))
            if where == "before":
                sentences.insert(0, digression)
                core_index = 1
            else:
                sentences.append(digression)
        return sentences, core_index

    def _core_phrase(self, item: Item, reported: int | None, kind: str, hedge: bool | None = None) -> str:
        rng = self._speech_rng
        if reported is None:
            phrase = _pick(rng, _VAGUE)
        elif kind == "probe":
            return self._probe_phrase(item, reported)
        else:
            phrase = _pick(rng, LEVEL_PHRASES[item.instrument][reported])
        if hedge is None:
            hedge = rng.random() < hedge_probability(self.openness)
        if hedge:
            at_minimum = reported == get_instrument(item.instrument).min_level
            if at_minimum or rng.random() < 0.5:  # "never, kind of" is not English: prefix only
                phrase = f"{_pick(rng, _HEDGE_PREFIXES)} {phrase}"
            else:
                phrase += _pick(rng, _HEDGE_SUFFIXES)
        if rng.random() < TOPIC_MENTION_PROBABILITY:
            phrase = f"{_pick(rng, _TOPIC_LEADS).format(t=item.topic)} {phrase}"
        if kind == "clarification":
            phrase = f"{_pick(rng, _CLARIFY_LEADS)} {phrase}"
        return phrase

    def _probe_phrase(self, item: Item, level: int) -> str:
        rng = self._speech_rng
        if item.instrument == "phq8":
            if level == 0:
                return _pick(rng, _PHQ8_PROBE_NONE)
            days = _PHQ8_PROBE_DAYS[level]
            words = _NUMBER_WORDS[days[int(rng.integers(len(days)))]]
        else:
            words = _pick(rng, _PCLC_PROBE_WORDS[level])
        return _pick(rng, _PROBE_TEMPLATES[item.instrument]).format(x=words)

    # -- speech units and timing ---------------------------------------------------------------

    def _unit_count(self, n_words: int, n_clause_ends: int) -> int:
        mean_units = max(float(self.patient.profile.units_per_answer), 1.0)
        wanted = 1 + int(self._speech_rng.poisson(mean_units - 1.0))
        least, most = unit_range(n_words, n_clause_ends)
        return int(np.clip(wanted, least, most))

    def _split_units(self, text: str) -> list[str]:
        """Inter-pausal units: cut between words, preferably at sentence and clause ends."""
        words = text.split()
        weights = np.array([CUT_WEIGHTS.get(w[-1], 1.0) for w in words[:-1]])
        return self._cut(text, self._unit_count(len(words), int(np.sum(weights > 1.0))))

    def _cut(self, text: str, k: int) -> list[str]:
        """``text`` cut into ``k`` units at word gaps drawn by CUT_WEIGHTS."""
        words = text.split()
        weights = np.array([CUT_WEIGHTS.get(w[-1], 1.0) for w in words[:-1]])
        if k == 1:
            return [text]
        cuts = np.sort(self._speech_rng.choice(len(words) - 1, size=k - 1, replace=False, p=weights / weights.sum()))
        bounds = [0, *(int(c) + 1 for c in cuts), len(words)]
        return [" ".join(words[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]

    def _speak(self, text: str, true: int, reported: int | None, kind: str, crisis: bool,
               statement: str | None = None) -> Answer:
        rng, profile = self._speech_rng, self.patient.profile
        texts = self._split_units(text)
        rates = profile.speech_rate_sps * _lognormal(rng, 1.0, UNIT_RATE_JITTER, len(texts))
        units = tuple(SpeechUnit(t, max(count_syllables(t) / r, MIN_UNIT_S)) for t, r in zip(texts, rates))
        n_pauses = len(units) - 1
        pauses = _lognormal(rng, profile.pause_s, profile.pause_sd_s, n_pauses)
        p_think = float(think_probability(profile.pause_s))
        thinking = rng.random(n_pauses) < p_think
        long_pauses = rng.lognormal(math.log(max(THINK_MEDIAN_PER_PAUSE_S * profile.pause_s, 1e-3)), THINK_SIGMA,
                                    n_pauses)
        pauses = tuple(float(p) for p in np.where(thinking, np.maximum(long_pauses, pauses), pauses))
        onset = float(_lognormal(rng, profile.onset_latency_s, profile.onset_latency_sd_s))
        contrast, noise_sd = (float(v) for v in prosody(profile.pitch_variability_st, self.patient.depression))
        noise = rng.normal(0.0, noise_sd, n_pauses + 1)
        end_cue = float(np.clip(0.5 + (rng.uniform(*END_CUE_RANGE) - 0.5) * contrast + noise[-1], 0.0, 1.0))
        cues = []
        for k, t in enumerate(texts[:-1]):
            bonus = SENTENCE_END_PAUSE_CUE_BONUS if t[-1] in ".?!" and not thinking[k] else 0.0
            cue = rng.uniform(*PAUSE_CUE_RANGE) + bonus
            cues.append(float(np.clip(0.5 + (cue - 0.5) * contrast + noise[k], 0.0, 1.0)))
        return Answer(text=" ".join(texts), units=units, pauses_s=pauses, onset_latency_s=onset,
                      end_cue=float(end_cue), pause_cues=tuple(cues), true_level=true, reported_level=reported,
                      vague=reported is None, crisis=crisis, kind=kind, risk_statement=statement)

    # -- nonverbal streams ---------------------------------------------------------------------

    def nonverbal(self, duration_s: float, speaking: bool, fps: float = 30.0) -> dict[str, np.ndarray]:
        """Face / gaze / pose / prosody streams for one segment, continuing the previous segment.

        Keys: "t" (s from the segment start), one per AU (0..5), "gaze_yaw", "gaze_pitch",
        "head_yaw", "head_pitch", "head_roll" (rad; pitch positive = up, nods dip negative),
        "posture" (rad slump), "pitch_hz" and "energy" (0..1; both zeros while listening)."""
        if not (math.isfinite(duration_s) and duration_s >= 0 and math.isfinite(fps) and fps > 0):
            raise ValueError("duration_s must be >= 0 and fps > 0")
        if self._face is None:
            self._face = _FaceState({}, float(self._face_rng.exponential(60.0 / BLINK_RATE_PER_MIN)))
        n, dt = int(round(duration_s * fps)), 1.0 / fps
        t = np.arange(n) * dt
        streams = {"t": t, **self._au_streams(t, dt, speaking), **self._gaze_streams(n, dt),
                   **self._head_streams(t, dt, speaking)}
        streams["posture"] = self.patient.profile.shoulder_posture + self._ou(
            "posture", 0.0, POSTURE_SD_RAD, POSTURE_TAU_S, n, dt)
        streams["pitch_hz"], streams["energy"] = self._voice_streams(t, dt, speaking)
        return streams

    def _keep(self, key: str, x: np.ndarray) -> np.ndarray:
        if len(x):
            self._face.level[key] = float(x[-1])
        return x

    def _ou(self, key: str, mean: float, sd: float, tau_s: float, n: int, dt: float) -> np.ndarray:
        """An Ornstein-Uhlenbeck stream that goes on from where process ``key`` stopped."""
        return self._keep(key, _ar1(self._face_rng, self._face.level.get(key, mean), mean, sd, tau_s, n, dt))

    def _first_order(self, key: str, gain: float, keep: float, x: np.ndarray) -> np.ndarray:
        """y[k] = gain * x[k] + keep * y[k-1], going on from where process ``key`` stopped."""
        if not len(x):
            return x
        return self._keep(key, lfilter([gain], [1.0, -keep], x, zi=[keep * self._face.level.get(key, 0.0)])[0])

    def _au_streams(self, t: np.ndarray, dt: float, speaking: bool) -> dict[str, np.ndarray]:
        rng, profile = self._face_rng, self.patient.profile
        out = {}
        for name, mean in profile.au_mean.items():
            if name == "AU12":  # a warmer patient smiles more: the observable side of rapport
                mean += RAPPORT_SMILE_GAIN * (self.rapport - self.baseline_rapport)
            x = self._ou(name, mean, profile.au_sd[name], AU_TAU_S, len(t), dt)
            if speaking and name in SPEECH_MOUTH_BOOST:  # the mouth opens once per syllable
                phase = rng.uniform(0, 2 * math.pi)
                x = x + SPEECH_MOUTH_BOOST[name] * 0.5 * (1 + np.sin(2 * math.pi * profile.speech_rate_sps * t + phase))
            out[name] = x
        if "AU45" in out:
            out["AU45"] = np.maximum(out["AU45"], self._blinks(t, dt))
        return {name: np.clip(x, 0.0, MAX_AU) for name, x in out.items()}

    def _blinks(self, t: np.ndarray, dt: float) -> np.ndarray:
        state, duration, spikes = self._face, len(t) * dt, np.zeros(len(t))
        while state.next_blink_s < duration:
            spikes = np.maximum(spikes, BLINK_PEAK * np.exp(-0.5 * ((t - state.next_blink_s) / BLINK_SD_S) ** 2))
            state.next_blink_s += BLINK_REFRACTORY_S + self._face_rng.exponential(
                60.0 / BLINK_RATE_PER_MIN - BLINK_REFRACTORY_S)
        state.next_blink_s -= duration
        return spikes

    def _gaze_streams(self, n: int, dt: float) -> dict[str, np.ndarray]:
        """Look-away episodes (a two-state Markov chain whose stationary share is the aversion)."""
        rng, state = self._face_rng, self._face
        depression = float(np.logaddexp(0.0, self.patient.depression))  # softplus, as the cohort
        share = self.gaze_aversion_share
        p_return = dt / GAZE_AVERSION_EPISODE_S
        p_avert = p_return * share / (1.0 - share)
        target, averted, current = np.zeros((n, 2)), state.averted, state.gaze_target
        for k, u in enumerate(rng.random(n)):
            if averted and u < p_return:
                averted, current = False, (0.0, 0.0)
            elif not averted and u < p_avert:
                yaw = rng.uniform(*GAZE_AVERT_YAW) * rng.choice((-1.0, 1.0))
                averted, current = True, (yaw, -rng.uniform(*GAZE_AVERT_PITCH) - GAZE_DOWN_PER_DEPRESSION * depression)
            target[k] = current
        state.averted, state.gaze_target = averted, current
        follow = 1.0 - math.exp(-dt / GAZE_SACCADE_TAU_S)
        return {name: self._first_order(name, follow, 1.0 - follow, target[:, axis])
                + self._ou(f"{name}_drift", 0.0, GAZE_JITTER_SD, GAZE_JITTER_TAU_S, n, dt)
                for axis, name in enumerate(("gaze_yaw", "gaze_pitch"))}

    def _head_streams(self, t: np.ndarray, dt: float, speaking: bool) -> dict[str, np.ndarray]:
        """Smooth velocity noise whose mean square per axis sums to head_motion_energy."""
        rng, n = self._face_rng, len(t)
        energy = max(float(self.patient.profile.head_motion_energy), 0.0)
        out = {}
        for share, name in zip(HEAD_AXIS_SHARE, ("head_yaw", "head_pitch", "head_roll")):
            omega = self._ou(f"{name}_velocity", 0.0, math.sqrt(energy * share), HEAD_VELOCITY_TAU_S, n, dt)
            out[name] = self._first_order(name, dt, 1.0 - dt / HEAD_POSITION_TAU_S, omega)
        if not speaking:  # small listener nods, added on top so they do not accumulate
            for _ in range(int(rng.poisson(NOD_RATE_PER_S * n * dt))):
                start, amplitude = rng.uniform(0.0, n * dt), rng.uniform(*NOD_AMPLITUDE_RAD)
                s = (t - start) / NOD_DURATION_S
                out["head_pitch"] = out["head_pitch"] - np.where((s >= 0) & (s <= 1),
                                                                 amplitude * np.sin(np.pi * s) ** 2, 0.0)
        return out

    def _voice_streams(self, t: np.ndarray, dt: float, speaking: bool) -> tuple[np.ndarray, np.ndarray]:
        if not speaking:
            return np.zeros(len(t)), np.zeros(len(t))
        rng, profile = self._face_rng, self.patient.profile
        semitones = self._ou("pitch_st", 0.0, profile.pitch_variability_st, PITCH_TAU_S, len(t), dt)
        syllables = np.sin(2 * math.pi * profile.speech_rate_sps * t + rng.uniform(0, 2 * math.pi))
        energy = ENERGY_MEAN + ENERGY_SYLLABLE_DEPTH * syllables + ENERGY_NOISE_SD * rng.standard_normal(len(t))
        return profile.pitch_hz * 2.0 ** (semitones / 12.0), np.clip(energy, 0.0, 1.0)
