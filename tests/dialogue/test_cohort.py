"""The synthetic cohort: calibration, determinism, split, severity effects, serialisation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dialogue.cohort import (
    AU_NAMES,
    BOUND_FEATURES,
    EFFECTS,
    REACTION_RANGES,
    TRAIT_NAMES,
    Cohort,
    CohortFormatError,
    Patient,
    cohort_statistics,
    crisis_eligible,
    feature_bounds,
    generate_cohort,
    population_moments,
    read_cohort,
)
from dialogue.instruments import score_pclc, score_phq8

# Tolerances: PHQ-8 from the brief (E-DAIC / DAIC-WOZ figures); PCL-C around the assumed
# target (mean 33, SD 14, 22 % >= 44), a little wider than the sampling error at n = 276.
PHQ_MEAN, PHQ_SD, PHQ_SHARE = (6.7, 0.8), (5.8, 0.8), (0.30, 0.06)
PCL_MEAN, PCL_SD, PCL_SHARE = (33.0, 3.0), (14.0, 2.5), (0.22, 0.07)


@pytest.fixture(scope="module")
def cohort() -> Cohort:
    return generate_cohort()


def _within(value: float, target: tuple[float, float]) -> bool:
    return abs(value - target[0]) <= target[1]


def _feature(cohort: Cohort, name: str) -> np.ndarray:
    return np.array([p.profile.feature(name) for p in cohort.patients])


def _phq_totals(cohort: Cohort) -> np.ndarray:
    return np.array([p.phq8_total for p in cohort.patients])


def test_default_cohort_statistics_match_the_corpora(cohort):
    s = cohort_statistics(cohort)
    assert s["n"] == 276
    assert _within(s["phq8"]["mean"], PHQ_MEAN), s["phq8"]
    assert _within(s["phq8"]["sd"], PHQ_SD), s["phq8"]
    assert _within(s["phq8"]["share_ge_10"], PHQ_SHARE), s["phq8"]
    assert _within(s["pclc"]["mean"], PCL_MEAN), s["pclc"]
    assert _within(s["pclc"]["sd"], PCL_SD), s["pclc"]
    assert _within(s["pclc"]["share_ge_44"], PCL_SHARE), s["pclc"]
    assert s["corr_phq8_pclc"] > 0.3


def test_calibrated_tables_reproduce_the_population_targets():
    # The hard-coded thresholds are the rounded fit; their population moments stay on target.
    mean, sd, share = population_moments("phq8")
    assert abs(mean - 6.7) < 0.1 and abs(sd - 5.8) < 0.1 and abs(share - 0.30) < 0.01
    mean, sd, share = population_moments("pclc")
    assert abs(mean - 33.0) < 0.3 and abs(sd - 14.0) < 0.3 and abs(share - 0.22) < 0.01


def test_statistics_hold_across_seeds():
    # Not a seed-0 accident: the PHQ-8 targets hold on average over other seeds too.
    stats = [cohort_statistics(generate_cohort(seed=s)) for s in range(1, 6)]
    assert _within(np.mean([s["phq8"]["mean"] for s in stats]), PHQ_MEAN)
    assert _within(np.mean([s["phq8"]["share_ge_10"] for s in stats]), PHQ_SHARE)
    assert _within(np.mean([s["pclc"]["mean"] for s in stats]), PCL_MEAN)


def test_same_seed_same_cohort_and_other_seed_differs(cohort):
    assert generate_cohort(seed=0).to_json() == cohort.to_json()
    other = generate_cohort(seed=1)
    assert other.to_json()["patients"] != cohort.to_json()["patients"]
    assert [p.phq8 for p in other.patients] != [p.phq8 for p in cohort.patients]


def test_split_is_speaker_disjoint_80_20_and_covers_everyone(cohort):
    train, held = cohort.train(), cohort.heldout()
    ids_train, ids_held = {p.id for p in train}, {p.id for p in held}
    assert not ids_train & ids_held
    assert ids_train | ids_held == {p.id for p in cohort.patients}
    assert len(ids_train) + len(ids_held) == len(cohort.patients) == len({p.id for p in cohort.patients})
    assert abs(len(held) - 0.2 * 276) <= 2 and abs(len(train) - 0.8 * 276) <= 2
    assert all(p.split == "heldout" and p.is_heldout() for p in held)
    assert all(p.split == "train" and not p.is_heldout() for p in train)
    assert [p.id for p in cohort.patients][:2] == ["S000", "S001"] and cohort.patients[-1].id == "S275"


def test_split_is_a_permutation_not_a_block(cohort):
    # A seeded permutation spreads held-out patients over the id range.
    held = [int(p.id[1:]) for p in cohort.heldout()]
    assert min(held) < 40 and max(held) > 236


def test_severity_conditions_the_profile_in_the_documented_direction(cohort):
    phq = _phq_totals(cohort)
    pcl = np.array([p.pclc_total for p in cohort.patients])

    def corr(x, y):
        return float(np.corrcoef(x, y)[0, 1])

    assert corr(_feature(cohort, "onset_latency_s"), phq) > 0.3
    assert corr(_feature(cohort, "pause_s"), phq) > 0.3
    assert corr(_feature(cohort, "AU12"), phq) < -0.2
    assert corr(_feature(cohort, "AU06"), phq) < -0.2
    assert corr(_feature(cohort, "AU04"), phq) > 0.2
    assert corr(_feature(cohort, "AU15"), phq) > 0.2
    assert corr(_feature(cohort, "gaze_aversion"), phq) > 0.2
    assert corr(_feature(cohort, "head_motion_energy"), phq) < -0.1
    assert corr(_feature(cohort, "speech_rate_sps"), phq) < -0.2
    assert corr(_feature(cohort, "pitch_variability_st"), phq) < -0.2
    assert corr(_feature(cohort, "shoulder_posture"), phq) > 0.2
    assert corr(_feature(cohort, "units_per_answer"), phq) < -0.1
    vigilance = np.array([p.traits["vigilance"] for p in cohort.patients])
    immediacy = np.array([p.traits["preferred_immediacy"] for p in cohort.patients])
    assert corr(vigilance, pcl) > 0.3
    assert corr(immediacy, pcl) < -0.2


def test_timing_magnitudes_follow_the_stated_assumptions(cohort):
    phq = _phq_totals(cohort)
    healthy, severe = phq < 5, phq >= 15
    latency, pause = _feature(cohort, "onset_latency_s"), _feature(cohort, "pause_s")
    rate = _feature(cohort, "speech_rate_sps")
    assert 0.6 <= latency[healthy].mean() <= 1.0 and 1.3 <= latency[severe].mean() <= 2.0
    assert 0.3 <= pause[healthy].mean() <= 0.5 and 0.7 <= pause[severe].mean() <= 1.2
    assert 3.5 <= rate[healthy].mean() <= 4.5
    assert 0.05 <= 1 - rate[severe].mean() / rate[healthy].mean() <= 0.25


def test_items_in_range_and_scorable(cohort):
    for p in cohort.patients:
        assert len(p.phq8) == 8 and all(0 <= v <= 3 for v in p.phq8)
        assert len(p.pclc) == 17 and all(1 <= v <= 5 for v in p.pclc)
        assert score_phq8(p.phq8).total == p.phq8_total
        assert score_pclc(p.pclc).total == p.pclc_total
        assert p.imputed == () and p.source == "synthetic" and p.gender in ("female", "male")
        assert set(p.profile.au_mean) == set(AU_NAMES) == set(p.profile.au_sd)
        assert all(0.0 <= v <= 5.0 for v in p.profile.au_mean.values())
        assert 0.0 <= p.profile.gaze_aversion <= 1.0 and p.profile.head_motion_energy > 0
        assert set(TRAIT_NAMES) <= set(p.traits)
        assert all(0.0 <= p.traits[k] <= 1.0 for k in TRAIT_NAMES if k != "verbosity" and k not in REACTION_RANGES)
        assert all(REACTION_RANGES[k][0] <= p.traits[k] <= REACTION_RANGES[k][1] for k in REACTION_RANGES)
        assert 0.0 <= p.traits["verbosity"] <= 2.0


def test_crisis_prone_only_among_severe_and_present(cohort):
    crisis = [p for p in cohort.patients if p.crisis_prone]
    assert crisis, "the default cohort must contain at least one crisis-prone patient"
    assert all(p.phq8_total >= 20 or p.phq8[1] == 3 for p in crisis)
    assert len(crisis) / len(cohort.patients) < 0.05
    big = generate_cohort(n=3000, seed=3)
    eligible = [p for p in big.patients if crisis_eligible(p.phq8)]
    rate = sum(p.crisis_prone for p in eligible) / len(eligible)
    assert abs(rate - EFFECTS["crisis_rate_among_severe"].base) < 0.12
    assert all(crisis_eligible(p.phq8) for p in big.patients if p.crisis_prone)


def test_feature_bounds_come_from_the_cohort(cohort):
    bounds = feature_bounds(cohort)
    assert set(bounds) == set(BOUND_FEATURES)
    assert {"AU12", "gaze_aversion", "onset_latency_s", "pause_s", "units_per_answer"} <= set(bounds)
    for name, (lo, hi) in bounds.items():
        values = _feature(cohort, name)
        assert lo < hi, name
        assert lo == pytest.approx(np.quantile(values, 0.05)) and hi == pytest.approx(np.quantile(values, 0.95))
    other = feature_bounds(generate_cohort(n=100, seed=7))
    assert any(other[k] != bounds[k] for k in bounds)
    # Only the severe half: latency bounds move up.
    severe = Cohort(tuple(p for p in cohort.patients if p.phq8_total >= 10), 0, "synthetic")
    assert feature_bounds(severe)["onset_latency_s"][0] > bounds["onset_latency_s"][0]
    wide = feature_bounds(cohort, 0.01, 0.99)
    assert wide["AU12"][0] <= bounds["AU12"][0] and wide["AU12"][1] >= bounds["AU12"][1]


def test_feature_bounds_reject_a_cohort_without_spread(cohort):
    single = Cohort(cohort.patients[:1], 0, "synthetic")
    with pytest.raises(ValueError, match="no spread"):
        feature_bounds(single)


def test_json_round_trip_is_exact(cohort, tmp_path):
    data = cohort.to_json()
    assert Cohort.from_json(data) == cohort
    text = json.dumps(data, allow_nan=False)
    assert Cohort.from_json(json.loads(text)) == cohort
    path = tmp_path / "cohort.json"
    path.write_text(json.dumps(cohort.to_json()))
    assert read_cohort(path) == cohort
    assert data["statistics"] == cohort_statistics(cohort)
    assert data["patients"][0]["phq8_total"] == cohort.patients[0].phq8_total
    assert "comorbidity_rho" in data["assumptions"]


def test_from_json_names_the_missing_field(cohort):
    data = cohort.to_json()
    del data["patients"][3]["pclc"]
    with pytest.raises(CohortFormatError, match="'pclc'"):
        Cohort.from_json(data)
    with pytest.raises(CohortFormatError, match="format"):
        Cohort.from_json({"patients": []})


def test_get_finds_patients_and_explains_unknown_ids(cohort):
    assert cohort.get("S010") is cohort.patients[10]
    assert isinstance(cohort.get("S010"), Patient)
    with pytest.raises(KeyError, match="S000..S275"):
        cohort.get("S999")


def test_generate_cohort_rejects_bad_arguments():
    with pytest.raises(ValueError, match="n must be"):
        generate_cohort(n=0)
    with pytest.raises(ValueError, match="heldout_fraction"):
        generate_cohort(heldout_fraction=1.5)


def test_patients_differ_in_how_they_respond_to_immediacy():
    """Some patients reciprocate the robot's immediacy, most compensate, fewer reciprocate the warier
    they are; the reaction lags by a patient's own amount and only reciprocators' preferences drift."""
    cohort = generate_cohort(2000, seed=5)
    slope = np.array([p.traits["reaction_slope"] for p in cohort.patients])
    wary = np.array([max(p.traits["gaze_avoidant"], p.traits["vigilance"]) for p in cohort.patients])
    carry = np.array([p.traits["reaction_carryover"] for p in cohort.patients])
    drift = np.array([p.traits["preference_drift"] for p in cohort.patients])
    assert 0.15 < (slope < 0).mean() < 0.45 and (slope > 0).mean() > 0.5
    assert (slope[wary > 0.7] < 0).mean() < (slope[wary < 0.3] < 0).mean()
    assert 0.18 < np.median(np.abs(slope)) < 0.32 and np.ptp(carry) > 0.5
    assert np.all(drift[slope > 0] == 0.0) and np.all(drift[slope < 0] > 0.0)


def _write_cohort(tmp_path, edit):
    import json

    data = generate_cohort(6, seed=1).to_json()
    edit(data["patients"][2])
    path = tmp_path / "cohort.json"
    path.write_text(json.dumps(data, allow_nan=True))
    return path


@pytest.mark.parametrize("field, value, says", [
    ("reaction_slope", 0.9, "outside its documented range -0.6..0.6"),
    ("reaction_carryover", -0.1, "outside its documented range 0.0..0.8"),
    ("preference_drift", float("nan"), "must be a finite number"),
    ("reaction_slope", float("inf"), "must be a finite number"),
    ("reaction_slope", "0.2", "must be a finite number"),
])
def test_a_cohort_file_with_a_bad_reaction_parameter_is_refused_naming_file_patient_field(tmp_path, field, value, says):
    def edit(patient):
        patient["traits"][field] = value

    path = _write_cohort(tmp_path, edit)
    with pytest.raises(CohortFormatError) as error:
        read_cohort(path)
    message = str(error.value)
    assert str(path) in message and "'S002'" in message and f"traits.{field}" in message and says in message
    assert "\n" not in message


def test_a_cohort_file_without_the_response_law_is_refused(tmp_path):
    path = _write_cohort(tmp_path, lambda patient: patient["traits"].pop("reaction_carryover"))
    with pytest.raises(CohortFormatError, match=r"'S002': missing field traits.reaction_carryover"):
        read_cohort(path)


@pytest.mark.parametrize("document, says", [
    ([], "a JSON list, expected an object"),
    ({"format": "ameca-sim/cohort", "version": 2, "seed": 0, "source": "synthetic", "patients": 5},
     "field patients must be a list"),
    ({"format": "ameca-sim/cohort", "version": 2, "seed": 0, "source": "synthetic", "patients": ["S000"]},
     "a cohort patient must be a JSON object"),
])
def test_a_malformed_cohort_document_is_one_line(tmp_path, document, says):
    import json

    path = tmp_path / "cohort.json"
    path.write_text(json.dumps(document))
    with pytest.raises(CohortFormatError, match=says) as error:
        read_cohort(path)
    assert str(path) in str(error.value)


def test_other_traits_and_a_compensators_drift_are_checked(tmp_path):
    def too_much(patient):
        patient["traits"]["preferred_immediacy"] = 1.9

    with pytest.raises(CohortFormatError, match=r"traits.preferred_immediacy = 1.9 is outside its documented range"):
        read_cohort(_write_cohort(tmp_path, too_much))

    def drifting(patient):
        patient["traits"].update(reaction_slope=0.3, preference_drift=0.2)

    with pytest.raises(CohortFormatError, match=r"traits.preference_drift must be 0 for a patient who compensates"):
        read_cohort(_write_cohort(tmp_path, drifting))
