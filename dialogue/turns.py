"""One answer's turn-taking, event by event, under a timing rule (the 5-D action of DESIGN.md).

The robot listens to the answer's speech units; at each silence it judges whether the turn
has ended: it takes the turn when its end-of-turn belief (the prosodic cue it hears) passes
a threshold set by the interruption tolerance, or when the silence reaches the maximum
wait, and speaks after its target latency. Taking the turn in a mid-answer pause is an
interruption (the rest of the answer is lost; an overlap when the patient resumes after the
robot starts). Backchannels are drawn at eligible pauses at the backchannel rate; one placed
in a pause the patient ends quickly is mistimed, and so is one that comes too soon after the
previous one (within BACKCHANNEL_MIN_GAP_S) or beyond MAX_BACKCHANNELS_PER_ANSWER in one answer:
"too many in a row" (DESIGN.md) reads as mechanical, not as listening.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Action bounds (DESIGN.md): latency (ds), max wait (s), backchannel rate, interruption
# tolerance, immediacy gain.
ACTION_LOW = np.array([10.0, 3.0, 0.40, 0.00, 0.85])
ACTION_HIGH = np.array([24.0, 9.0, 0.85, 0.70, 1.15])

# Assumptions. A pause counts for a backchannel when it is at least this long; a backchannel
# needs the pause to last this long after its onset to land before the patient resumes.
BACKCHANNEL_ELIGIBLE_S = 0.35
# 0.27 s: the nominal twin's nod apex comes 0.26-0.28 s after its command (measured on the closed-loop
# session), so the event level and the physical level count the same nods as landed.
BACKCHANNEL_LANDS_S = 0.27
BACKCHANNEL_ONSET_S = 0.20  # listener reaction time to a pause (Ward & Tsukahara 2000 style)
# Assumptions: listeners space backchannels by several seconds (Ward & Tsukahara 2000 find
# ~1 per 5-10 s of speech); one within 1.5 s of the previous, or a third in one answer, is bad.
BACKCHANNEL_MIN_GAP_S = 1.5
MAX_BACKCHANNELS_PER_ANSWER = 2
# The cue threshold falls from 0.95 (tolerance 0: wait for an unmistakable cue) to 0.45
# (tolerance 0.7: take the turn on a modest cue).
CUE_THRESHOLD_AT_ZERO = 0.95
CUE_THRESHOLD_SLOPE = 0.5 / 0.7
# Silence after the true end of the answer beyond this is an awkward wait for the patient.
AWKWARD_AFTER_S = 1.5
# An interrupted patient talks over the robot for up to this long before yielding.
OVERLAP_YIELD_S = 0.6


@dataclass(frozen=True)
class TimingAction:
    latency_ds: float
    max_wait_s: float
    backchannel_rate: float
    interruption_tolerance: float
    immediacy_gain: float

    @staticmethod
    def from_array(values) -> TimingAction:
        values = np.asarray(values, dtype=float)
        if values.shape != (5,) or not np.all(np.isfinite(values)):
            raise ValueError("a timing action is 5 finite numbers")
        clipped = np.clip(values, ACTION_LOW, ACTION_HIGH)
        return TimingAction(*clipped.tolist())

    def to_array(self) -> np.ndarray:
        return np.array([self.latency_ds, self.max_wait_s, self.backchannel_rate,
                         self.interruption_tolerance, self.immediacy_gain])

    @property
    def cue_threshold(self) -> float:
        return CUE_THRESHOLD_AT_ZERO - CUE_THRESHOLD_SLOPE * self.interruption_tolerance


# The rule the text interview uses by default: its cue threshold (0.66) sits between the
# patient model's noise-free mid-answer pause cues (at most 0.65) and end-of-turn cues (at least
# 0.70), so it rarely interrupts or waits out the maximum on clear prosody; flat-voiced,
# depressed patients' noisier cues overlap, and their long thinking pauses outlast 3.5 s.
RULE_ACTION = TimingAction(latency_ds=12.0, max_wait_s=3.5, backchannel_rate=0.6,
                           interruption_tolerance=0.4, immediacy_gain=1.0)


@dataclass(frozen=True)
class TurnOutcome:
    units_heard: int  # speech units the robot let the patient finish
    interrupted: bool
    overlap_s: float  # patient speech over the robot's (after an interruption)
    wasted_wait_s: float  # silence past the true end before the robot speaks, beyond its latency
    response_gap_s: float  # silence from the patient's last word to the robot's first
    backchannels: int
    good_backchannels: int
    duration_s: float  # from the end of the question to the robot's next words
    backchannel_times_s: tuple[float, ...] = ()  # from the end of the question


def simulate_turn(pauses_s, pause_cues, end_cue: float, unit_durations_s, onset_latency_s: float,
                  action: TimingAction, rng: np.random.Generator) -> TurnOutcome:
    """Play one answer against ``action``; ``pause_cues`` are the cues heard at each pause."""
    threshold = action.cue_threshold
    latency_s = action.latency_ds / 10.0
    elapsed = onset_latency_s
    backchannels = good = 0
    times: list[float] = []
    for k, duration in enumerate(unit_durations_s):
        elapsed += duration
        if k == len(pauses_s):  # the final unit: the true end of the turn
            break
        pause, cue = pauses_s[k], pause_cues[k]
        if pause >= BACKCHANNEL_ELIGIBLE_S and rng.random() < action.backchannel_rate:
            at = elapsed + BACKCHANNEL_ONSET_S
            backchannels += 1
            spaced = not times or at - times[-1] >= BACKCHANNEL_MIN_GAP_S
            good += (pause - BACKCHANNEL_ONSET_S >= BACKCHANNEL_LANDS_S and spaced
                     and backchannels <= MAX_BACKCHANNELS_PER_ANSWER)
            times.append(at)
        decide_at = 0.0 if cue >= threshold else action.max_wait_s
        if decide_at < pause:  # the robot takes the turn inside a mid-answer pause
            # The patient had more to say: they resume into the robot's speech and stop on
            # hearing it, after at most OVERLAP_YIELD_S.
            overlap = min(OVERLAP_YIELD_S, unit_durations_s[k + 1])
            start = decide_at + latency_s
            return TurnOutcome(k + 1, True, overlap, 0.0, start, backchannels, good, elapsed + start,
                               tuple(times))
        elapsed += pause
    decide_at = 0.0 if end_cue >= threshold else action.max_wait_s
    gap = decide_at + latency_s
    wasted = max(0.0, decide_at)
    return TurnOutcome(len(unit_durations_s), False, 0.0, wasted, gap, backchannels, good, elapsed + gap,
                       tuple(times))
