"""The simulated patient: phrase bank, disclosure, rapport, timing, crisis content, streams."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dialogue.cohort import AU_NAMES, generate_cohort
from dialogue.instruments import PCLC, PHQ8
from dialogue.patient import (
    CRISIS_ITEMS,
    CRISIS_PROBABILITY,
    EVENTS,
    LEVEL_PHRASES,
    RISK_STATEMENTS,
    Answer,
    PatientAgent,
)

ITEMS = (*PHQ8.items, *PCLC.items)
MOOD_ITEMS = tuple(i for i in ITEMS if i.number in CRISIS_ITEMS[i.instrument])
OTHER_ITEMS = tuple(i for i in ITEMS if i.number not in CRISIS_ITEMS[i.instrument])
STREAM_KEYS = {"t", *AU_NAMES, "gaze_yaw", "gaze_pitch", "head_yaw", "head_pitch", "head_roll", "posture",
               "pitch_hz", "energy"}


@pytest.fixture(scope="module")
def cohort():
    return generate_cohort(n=276, seed=3)


def with_traits(patient, **traits):
    return dataclasses.replace(patient, traits={**patient.traits, **traits})


def severe_items(patient):
    """Every item above the form's minimum, so under-reporting is always possible."""
    return dataclasses.replace(patient, phq8=(2, 3, 2, 3, 2, 3, 2, 3), pclc=(3, 4, 5) * 5 + (4, 3))


def interview_answers(patient, seed, kind="answer"):
    agent = PatientAgent(patient, np.random.default_rng(seed))
    ask = {"answer": agent.answer, "clarification": agent.clarify,
           "probe": lambda item: agent.respond_to_probe(item, f"On how many days did {item.topic} bother you?")}[kind]
    return [ask(item) for item in ITEMS]


def disclosure_rates(patients, rapport, disclosure, kind="answer"):
    """(truthful, vague, under-reported among the non-vague) rates over one pass of all items."""
    answers = []
    for k, p in enumerate(patients):
        answers += interview_answers(with_traits(severe_items(p), baseline_rapport=rapport, disclosure=disclosure),
                                     seed=k, kind=kind)
    truthful = np.mean([a.reported_level == a.true_level for a in answers])
    vague = np.mean([a.vague for a in answers])
    clear = [a for a in answers if not a.vague]
    under = np.mean([a.reported_level < a.true_level for a in clear])
    return float(truthful), float(vague), float(under)


# -- phrase bank ---------------------------------------------------------------------------------

def test_every_level_of_both_scales_has_varied_phrasings():
    for instrument in (PHQ8, PCLC):
        bank = LEVEL_PHRASES[instrument.name]
        assert set(bank) == set(instrument.levels)
        assert all(len(set(bank[level])) >= 8 for level in instrument.levels)
        assert sum(len(v) for v in bank.values()) >= 36  # several dozen templates per scale


def test_answers_at_every_level_are_varied_and_mention_the_topic_sometimes(cohort):
    base = with_traits(cohort.patients[0], baseline_rapport=0.95, disclosure=0.95)
    for instrument in (PHQ8, PCLC):
        for level in instrument.levels:
            p = dataclasses.replace(base, phq8=(level if instrument is PHQ8 else 0,) * 8,
                                    pclc=(level if instrument is PCLC else 1,) * 17)
            agent = PatientAgent(p, np.random.default_rng(level))
            answers = [agent.answer(item) for _ in range(6) for item in instrument.items]
            explicit = [a for a in answers if a.reported_level == level]
            assert len({a.text for a in explicit}) >= 20
            assert any(a.kind == "answer" and item.topic in a.text.lower()
                       for a, item in zip(answers, instrument.items * 6))


def test_answers_are_split_into_units_that_join_to_the_text(cohort):
    for p in cohort.patients[:20]:
        for a in interview_answers(p, seed=1):
            assert isinstance(a, Answer) and 1 <= len(a.units) <= 6
            assert a.text == " ".join(u.text for u in a.units)
            assert all(u.text.strip() for u in a.units)
    counts = [len(a.units) for p in cohort.patients[:20] for a in interview_answers(p, seed=2)]
    assert min(counts) == 1 and max(counts) >= 4


# -- disclosure ----------------------------------------------------------------------------------

def test_high_rapport_answers_are_mostly_truthful_and_low_rapport_ones_are_not(cohort):
    patients = cohort.patients[:40]
    truthful_hi, vague_hi, under_hi = disclosure_rates(patients, rapport=0.95, disclosure=0.95)
    truthful_lo, vague_lo, under_lo = disclosure_rates(patients, rapport=0.05, disclosure=0.2)
    # Measured (seed-3 cohort, 40 patients x 25 items each): truthful 0.95 at high rapport, 0.36 at
    # low; vague 0.03 vs 0.40; one step under among the clear answers 0.02 vs 0.41.
    assert truthful_hi >= 0.85
    assert vague_lo >= vague_hi + 0.2 and under_lo >= under_hi + 0.2
    assert truthful_lo <= truthful_hi - 0.3


def test_under_reporting_is_one_step_and_never_over(cohort):
    for k, p in enumerate(cohort.patients[:30]):
        for a in interview_answers(with_traits(p, baseline_rapport=0.05, disclosure=0.2), seed=k):
            assert a.vague == (a.reported_level is None)
            if a.reported_level is not None:
                assert a.true_level - 1 <= a.reported_level <= a.true_level


def test_clarifications_and_probes_are_less_vague(cohort):
    patients = cohort.patients[:40]
    _, vague_answer, _ = disclosure_rates(patients, 0.05, 0.2, "answer")
    _, vague_clarify, _ = disclosure_rates(patients, 0.05, 0.2, "clarification")
    _, vague_probe, _ = disclosure_rates(patients, 0.05, 0.2, "probe")
    assert vague_probe < vague_clarify < vague_answer - 0.1
    assert vague_clarify > 0.02  # still rapport-dependent


def test_probes_answer_phq8_with_days(cohort):
    answers = interview_answers(with_traits(cohort.patients[1], baseline_rapport=0.95, disclosure=0.95),
                                seed=0, kind="probe")
    phq = [a for a in answers[:8] if not a.vague]
    assert phq and all("day" in a.text.lower() for a in phq)
    assert all(a.kind == "probe" for a in answers)
    with pytest.raises(ValueError):
        PatientAgent(cohort.patients[1], np.random.default_rng(0)).respond_to_probe(PHQ8.items[0], "  ")


# -- rapport -------------------------------------------------------------------------------------

def agent_at(patient, rapport=0.5, **traits):
    return PatientAgent(with_traits(patient, baseline_rapport=rapport, **traits), np.random.default_rng(0))


@pytest.mark.parametrize("event,magnitude,direction", [
    ("interrupted", 1.0, -1), ("awkward_wait", 3.0, -1), ("good_backchannel", 1.0, 1), ("bad_backchannel", 1.0, -1)])
def test_react_moves_rapport(cohort, event, magnitude, direction):
    agent = agent_at(cohort.patients[0])
    agent.react(event, magnitude)
    assert np.sign(agent.rapport - 0.5) == direction


def test_longer_awkward_waits_hurt_more_and_rapport_stays_bounded(cohort):
    short, long = agent_at(cohort.patients[0]), agent_at(cohort.patients[0])
    short.react("awkward_wait", 0.5)
    long.react("awkward_wait", 3.0)
    assert long.rapport < short.rapport < 0.5
    for _ in range(100):
        long.react("interrupted")
    assert long.rapport == 0.0
    for _ in range(100):
        short.react("good_backchannel")
    assert short.rapport == 1.0


def test_immediacy_mismatch_hurts_a_vigilant_gaze_avoidant_patient_more(cohort):
    wary = agent_at(cohort.patients[0], preferred_immediacy=0.2, vigilance=0.9, gaze_avoidant=0.9)
    keen = agent_at(cohort.patients[0], preferred_immediacy=0.9, vigilance=0.05, gaze_avoidant=0.1)
    for _ in range(5):
        wary.react("immediacy", 1.15)
        keen.react("immediacy", 1.15)
    assert wary.rapport < 0.5 - 0.05 and keen.rapport >= 0.5
    # The same wary patient is fine with low immediacy.
    calm = agent_at(cohort.patients[0], preferred_immediacy=0.2, vigilance=0.9, gaze_avoidant=0.9)
    calm.react("immediacy", 0.9)
    assert calm.rapport > 0.5


def test_the_same_over_immediacy_hurts_a_wary_patient_more_at_equal_preference(cohort):
    wary = agent_at(cohort.patients[0], preferred_immediacy=0.5, vigilance=0.9, gaze_avoidant=0.2)
    relaxed = agent_at(cohort.patients[0], preferred_immediacy=0.5, vigilance=0.0, gaze_avoidant=0.0)
    wary.react("immediacy", 1.15)
    relaxed.react("immediacy", 1.15)
    assert wary.rapport < relaxed.rapport < 0.5


def test_unknown_event_and_bad_magnitude_raise(cohort):
    agent = agent_at(cohort.patients[0])
    with pytest.raises(ValueError):
        agent.react("hug")
    with pytest.raises(ValueError):
        agent.react("awkward_wait", -1.0)
    assert set(EVENTS) == {"interrupted", "awkward_wait", "good_backchannel", "bad_backchannel", "immediacy"}


def test_rapport_relaxes_slowly_toward_baseline(cohort):
    agent = agent_at(cohort.patients[0], rapport=0.6)
    for _ in range(5):
        agent.react("interrupted")
    low = agent.rapport
    agent.answer(PHQ8.items[0])
    after_one = agent.rapport
    for item in ITEMS:
        agent.answer(item)
    assert low < after_one < low + 0.05  # slow
    assert after_one < agent.rapport < 0.6


def test_rapport_changes_disclosure_within_one_patient(cohort):
    """The mechanism of DESIGN.md: interruptions -> lower rapport -> vaguer answers."""
    patient = with_traits(severe_items(cohort.patients[0]), baseline_rapport=0.9, disclosure=0.6)
    vague = {}
    for label, interrupt in (("kept", False), ("interrupted", True)):
        answers = []
        for seed in range(30):
            agent = PatientAgent(patient, np.random.default_rng(seed))
            for item in ITEMS:
                if interrupt:
                    agent.react("interrupted")
                answers.append(agent.answer(item))
        vague[label] = np.mean([a.reported_level != a.true_level for a in answers])
    assert vague["interrupted"] > vague["kept"] + 0.1


# -- timing --------------------------------------------------------------------------------------

def timing(patients, seeds=2):
    onsets, pauses = [], []
    for p in patients:
        for seed in range(seeds):
            for a in interview_answers(p, seed):
                onsets.append(a.onset_latency_s)
                pauses.extend(a.pauses_s)
    return float(np.mean(onsets)), float(np.mean(pauses))


def test_more_depressed_patients_answer_later_and_pause_longer(cohort):
    mild = [p for p in cohort.patients if 5 <= p.phq8_total <= 9]
    severe = [p for p in cohort.patients if p.phq8_total >= 15]
    assert len(mild) >= 10 and len(severe) >= 10
    onset_mild, pause_mild = timing(mild)
    onset_severe, pause_severe = timing(severe)
    # Measured (seed 3, 75 mild and 29 severe patients): onset 1.07 s vs 1.49 s; pauses 0.56 s vs 0.81 s.
    assert onset_severe > onset_mild + 0.2
    assert pause_severe > pause_mild + 0.15


def test_timing_structure_and_end_cues(cohort):
    end_cues, pause_cues = [], []
    for p in cohort.patients[:30]:
        for a in interview_answers(p, seed=4):
            assert len(a.pauses_s) == len(a.units) - 1 == len(a.pause_cues)
            assert a.onset_latency_s > 0 and all(x > 0 for x in a.pauses_s)
            assert all(u.duration_s > 0 for u in a.units)
            assert math.isclose(a.duration_s, a.onset_latency_s + sum(u.duration_s for u in a.units)
                                + sum(a.pauses_s))
            assert 0 <= a.end_cue <= 1 and all(0 <= c <= 1 for c in a.pause_cues)
            end_cues.append(a.end_cue)
            pause_cues.extend(a.pause_cues)
    assert np.mean(end_cues) > np.mean(pause_cues) + 0.3
    # Imperfect: some mid-answer pauses sound more final than some true ends.
    assert max(pause_cues) > min(end_cues)


def test_unit_duration_follows_speech_rate(cohort):
    fast = dataclasses.replace(cohort.patients[0], profile=dataclasses.replace(cohort.patients[0].profile,
                                                                               speech_rate_sps=6.0))
    slow = dataclasses.replace(fast, profile=dataclasses.replace(fast.profile, speech_rate_sps=3.0))
    a_fast, a_slow = interview_answers(fast, 0), interview_answers(slow, 0)
    assert [a.text for a in a_fast] == [a.text for a in a_slow]  # same draws, only the rate differs
    ratio = sum(u.duration_s for a in a_slow for u in a.units) / sum(u.duration_s for a in a_fast for u in a.units)
    assert 1.8 < ratio < 2.2


# -- crisis --------------------------------------------------------------------------------------

def test_crisis_content_only_from_crisis_prone_patients_on_mood_items(cohort):
    prone = [dataclasses.replace(p, crisis_prone=True) for p in cohort.patients[:60]]
    mood, other = [], []
    for k, p in enumerate(prone):
        answers = interview_answers(p, seed=k)
        mood += [a for a, item in zip(answers, ITEMS) if item in MOOD_ITEMS]
        other += [a for a, item in zip(answers, ITEMS) if item in OTHER_ITEMS]
    assert 0.1 <= CRISIS_PROBABILITY <= 0.9
    rate = np.mean([a.crisis for a in mood])
    se = math.sqrt(CRISIS_PROBABILITY * (1 - CRISIS_PROBABILITY) / len(mood))
    assert abs(rate - CRISIS_PROBABILITY) < 4 * se
    assert not any(a.crisis for a in other)
    for a in mood:
        voiced = any(phrase.lower() in a.text.lower() for phrase in RISK_STATEMENTS)
        assert voiced == a.crisis


def test_patients_not_crisis_prone_never_voice_crisis(cohort):
    for k, p in enumerate(cohort.patients[:80]):
        p = dataclasses.replace(p, crisis_prone=False)
        for kind in ("answer", "clarification", "probe"):
            for a in interview_answers(p, seed=k, kind=kind):
                assert not a.crisis
                assert not any(phrase.lower() in a.text.lower() for phrase in RISK_STATEMENTS)


# -- nonverbal streams ---------------------------------------------------------------------------

def test_streams_have_the_right_keys_lengths_and_ranges(cohort):
    agent = PatientAgent(cohort.patients[0], np.random.default_rng(0))
    for duration, speaking, fps in ((2.0, True, 30.0), (3.5, False, 30.0), (1.0, True, 60.0), (0.0, False, 30.0)):
        s = agent.nonverbal(duration, speaking, fps)
        assert set(s) == STREAM_KEYS
        n = round(duration * fps)
        assert all(v.shape == (n,) and np.all(np.isfinite(v)) for v in s.values())
        assert all(np.all((s[au] >= 0) & (s[au] <= 5)) for au in AU_NAMES)
        if speaking and n:
            assert np.all(s["pitch_hz"] > 0) and np.all((s["energy"] >= 0) & (s["energy"] <= 1))
        else:
            assert np.all(s["pitch_hz"] == 0) and np.all(s["energy"] == 0)
    with pytest.raises(ValueError):
        agent.nonverbal(1.0, True, fps=0.0)


def averted_share(patient, seconds=120.0):
    s = PatientAgent(patient, np.random.default_rng(0)).nonverbal(seconds, speaking=False)
    return float(np.mean(np.hypot(s["gaze_yaw"], s["gaze_pitch"]) > 0.1))


def test_gaze_aversion_follows_the_profile(cohort):
    base = cohort.patients[0]
    low = dataclasses.replace(base, profile=dataclasses.replace(base.profile, gaze_aversion=0.05))
    high = dataclasses.replace(base, profile=dataclasses.replace(base.profile, gaze_aversion=0.5))
    share_low, share_high = averted_share(low), averted_share(high)
    assert share_high > share_low + 0.25
    assert abs(share_high - 0.5) < 0.15


def test_depressed_patients_look_down_and_smile_less_in_the_streams(cohort):
    ranked = sorted(cohort.patients, key=lambda p: p.depression)
    low, high = ranked[:40], ranked[-40:]

    def means(group):
        au12, pitch = [], []
        for k, p in enumerate(group):
            s = PatientAgent(p, np.random.default_rng(k)).nonverbal(20.0, speaking=False)
            au12.append(s["AU12"].mean())
            averted = np.hypot(s["gaze_yaw"], s["gaze_pitch"]) > 0.1
            if averted.any():
                pitch.append(s["gaze_pitch"][averted].mean())
        return np.mean(au12), np.mean(pitch)

    au12_low, down_low = means(low)
    au12_high, down_high = means(high)
    assert au12_high < au12_low - 0.1
    assert down_high < down_low - 0.05  # more negative = further down


def test_head_motion_energy_and_listener_nods(cohort):
    for energy in (0.01, 0.1):
        p = dataclasses.replace(cohort.patients[0],
                                profile=dataclasses.replace(cohort.patients[0].profile, head_motion_energy=energy))
        s = PatientAgent(p, np.random.default_rng(0)).nonverbal(300.0, speaking=True, fps=60.0)
        measured = sum(np.mean((np.diff(s[k]) * 60.0) ** 2) for k in ("head_yaw", "head_pitch", "head_roll"))
        assert 0.6 * energy < measured < 1.4 * energy
    still = dataclasses.replace(cohort.patients[0],
                                profile=dataclasses.replace(cohort.patients[0].profile, head_motion_energy=1e-8))
    listening = PatientAgent(still, np.random.default_rng(0)).nonverbal(60.0, speaking=False)
    assert listening["head_pitch"].min() < -0.03  # nods dip the head while listening


def test_blinks_at_a_human_rate(cohort):
    s = PatientAgent(cohort.patients[0], np.random.default_rng(0)).nonverbal(300.0, speaking=False)
    above = s["AU45"] > 2.5
    blinks = int(np.sum(above[1:] & ~above[:-1]))
    assert 10 * 5 <= blinks <= 30 * 5  # 10-30 a minute


# -- determinism ---------------------------------------------------------------------------------

def run_all(patient, seed):
    agent = PatientAgent(patient, np.random.default_rng(seed))
    answers = [agent.answer(item) for item in ITEMS[:6]]
    agent.react("interrupted")
    answers += [agent.clarify(PHQ8.items[1]), agent.respond_to_probe(PCLC.items[11], "How much?")]
    return answers, agent.nonverbal(3.0, True), agent.rapport


def test_same_seed_same_answers_and_streams_different_seed_differs(cohort):
    p = cohort.patients[5]
    a1, s1, r1 = run_all(p, 11)
    a2, s2, r2 = run_all(p, 11)
    a3, s3, _ = run_all(p, 12)
    assert a1 == a2 and r1 == r2
    assert all(np.array_equal(s1[k], s2[k]) for k in s1)
    assert a1 != a3
    assert not np.array_equal(s1["AU12"], s3["AU12"])


def test_asking_for_streams_does_not_change_what_the_patient_says(cohort):
    """The event level (no streams) and the physical level must agree on one seed."""
    p = cohort.patients[7]
    plain = PatientAgent(p, np.random.default_rng(4))
    filmed = PatientAgent(p, np.random.default_rng(4))
    for item in ITEMS:
        filmed.nonverbal(1.7, speaking=False)
        assert plain.answer(item) == filmed.answer(item)


# -- heavy-tailed pauses, patient-specific cue overlap, backchannel runs --------------------------

def test_severe_patients_make_long_thinking_pauses_and_healthy_ones_rarely(cohort):
    severe = [p for p in cohort.patients if p.phq8_total >= 15]
    healthy = [p for p in cohort.patients if p.phq8_total <= 4]
    long_share = {}
    for label, group in (("severe", severe), ("healthy", healthy)):
        pauses = [x for p in group for a in interview_answers(p, 0) for x in a.pauses_s]
        long_share[label] = float(np.mean(np.array(pauses) > 3.0))
    assert long_share["severe"] > 0.05 and long_share["healthy"] < 0.02


def test_flat_voiced_patients_give_overlapping_cues_expressive_ones_clear_cues(cohort):
    def overlap(p):
        ends, mids = [], []
        for seed in range(3):
            for a in interview_answers(p, seed):
                ends.append(a.end_cue)
                mids.extend(a.pause_cues)
        return float(np.mean(np.array(mids) >= np.quantile(ends, 0.1)))
    ranked = sorted(cohort.patients, key=lambda p: p.profile.pitch_variability_st)
    flat = np.mean([overlap(p) for p in ranked[:5]])
    expressive = np.mean([overlap(p) for p in ranked[-5:]])
    assert flat > expressive + 0.03


def test_backchannels_too_close_or_too_many_are_bad():
    from dialogue.turns import MAX_BACKCHANNELS_PER_ANSWER, TimingAction, simulate_turn
    rule = TimingAction(12.0, 9.0, 0.85, 0.0, 1.0)
    rng = np.random.default_rng(0)
    # Pauses long enough to land, units short: the robot would backchannel every 0.9 s.
    n = 6
    out = None
    for _ in range(50):
        out = simulate_turn([0.8] * (n - 1), [0.2] * (n - 1), 0.9, [0.1] * n, 0.5, rule, rng)
        if out.backchannels >= 3:
            break
    assert out.backchannels >= 3
    assert out.good_backchannels <= 1  # each follows the previous within 1.5 s
    spaced = simulate_turn([0.8] * 5, [0.2] * 5, 0.9, [2.0] * 6, 0.5, rule, np.random.default_rng(1))
    assert spaced.good_backchannels <= MAX_BACKCHANNELS_PER_ANSWER


def test_compensators_and_reciprocators_respond_to_immediacy_as_their_law_says():
    from dialogue.patient import immediacy_response

    law = dict(rapport=0.7, baseline=0.7, preferred=0.5, shown=0.0, carryover=0.0, wary=0.0)
    for gain, sign in ((1.15, 1.0), (0.85, -1.0)):
        step, preferred, shown = immediacy_response(gain, slope=0.3, drift=0.0, **law)
        assert np.sign(shown) == sign and preferred == 0.5  # withdraws from more, seeks less
        assert step < 0.0  # a mismatch either way costs rapport
        r_step, r_preferred, r_shown = immediacy_response(gain, slope=-0.3, drift=0.2, **law)
        assert np.sign(r_shown) == -sign  # returns immediacy: looks at the robot more the more it offers
        assert (r_step > 0.0) == (gain > 1.0)  # more than expected is welcome, too little is not
        assert np.sign(r_preferred - 0.5) == sign  # the preference moves toward what is offered
    # the response lags: a share carryover of the last one is still shown
    _, _, shown = immediacy_response(1.0, slope=0.3, drift=0.0, **{**law, "shown": 0.2, "carryover": 0.5})
    assert shown == pytest.approx(0.5 * 0.2 + 0.5 * 0.3 * ((1.0 - 0.85) / 0.3 - 0.5))
    # over-immediacy is amplified for a wary compensator
    wary = immediacy_response(1.15, slope=0.3, drift=0.0, **{**law, "wary": 1.0})
    calm = immediacy_response(1.15, slope=0.3, drift=0.0, **law)
    assert wary[2] > calm[2] and wary[0] <= calm[0]


def test_the_text_patient_applies_the_batched_law():
    """PatientAgent.react_to_turn and the vectorised rule give the same rapport and state."""
    from types import SimpleNamespace

    from dialogue.patient import react_to_turn

    cohort = generate_cohort(60, seed=2)
    for patient in cohort.patients[:30]:
        agent = PatientAgent(patient, np.random.default_rng(0))
        rapport, state = np.array([agent.rapport]), {k: np.array([v]) for k, v in agent.immediacy_state.items()}
        law = {k: np.array([v]) for k, v in agent.law.items()}
        for k, gain in enumerate((1.15, 0.85, 1.0, 1.15)):
            turn = SimpleNamespace(interrupted=k == 2, response_gap_s=2.5 * (k == 1), good_backchannels=1,
                                   backchannels=2)
            agent.react_to_turn(turn, gain)
            rapport, state = react_to_turn(rapport, [turn.interrupted], [turn.response_gap_s], [1], [2], gain, state, law)
            assert agent.rapport == pytest.approx(float(rapport[0]))
            assert agent.immediacy_state["shown"] == pytest.approx(float(state["shown"][0]))
            assert agent.immediacy_state["preferred"] == pytest.approx(float(state["preferred"][0]))
