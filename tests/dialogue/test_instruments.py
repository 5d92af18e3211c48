"""Scoring against hand-computed cases, boundaries included, and clear errors on bad input."""

import math

import pytest

from dialogue.instruments import PCLC, PHQ8, ScoringError, score, score_pclc, score_phq8


def test_items_are_the_published_forms():
    assert len(PHQ8.items) == 8 and len(PCLC.items) == 17
    assert PHQ8.levels == (0, 1, 2, 3) and PCLC.levels == (1, 2, 3, 4, 5)
    assert [i.cluster for i in PCLC.items] == ["B"] * 5 + ["C"] * 7 + ["D"] * 5
    assert PHQ8.items[1].text == "Feeling down, depressed, or hopeless"
    assert PCLC.items[16].text == "Feeling jumpy or easily startled?"
    assert [i.key for i in PHQ8.items][0] == "PHQ_8NoInterest"


@pytest.mark.parametrize("answers, total, band, positive", [
    ([0] * 8, 0, "none", False),
    ([1, 1, 1, 1, 0, 0, 0, 0], 4, "none", False),
    ([1, 1, 1, 1, 1, 0, 0, 0], 5, "mild", False),
    ([2, 1, 1, 1, 1, 1, 1, 1], 9, "mild", False),
    ([2, 2, 1, 1, 1, 1, 1, 1], 10, "moderate", True),
    ([2, 2, 2, 2, 2, 2, 1, 1], 14, "moderate", True),
    ([2, 2, 2, 2, 2, 2, 2, 1], 15, "moderately severe", True),
    ([3, 3, 3, 2, 2, 2, 2, 2], 19, "moderately severe", True),
    ([3, 3, 3, 3, 2, 2, 2, 2], 20, "severe", True),
    ([3] * 8, 24, "severe", True),
])
def test_phq8_totals_bands_and_the_9_10_boundary(answers, total, band, positive):
    result = score_phq8(answers)
    assert (result.total, result.band, result.positive, result.complete) == (total, band, positive, True)


def test_phq8_cutpoint_is_configurable():
    answers = [1] * 8  # total 8
    assert score_phq8(answers, cutpoint=8).positive is True
    assert score_phq8(answers, cutpoint=9).positive is False


def pclc(b, c, d):
    return list(b) + list(c) + list(d)


def test_pclc_cluster_rule_and_one_symptom_short():
    meets = pclc([3, 1, 1, 1, 1], [3, 3, 3, 1, 1, 1, 1], [3, 3, 1, 1, 1])
    result = score_pclc(meets)
    assert (result.cluster_b, result.cluster_c, result.cluster_d) == (1, 3, 2)
    assert result.cluster_rule is True and result.total == 29  # the lowest total that can meet it
    short_c = pclc([3, 1, 1, 1, 1], [3, 3, 2, 1, 1, 1, 1], [3, 3, 1, 1, 1])
    assert score_pclc(short_c).cluster_rule is False
    short_d = pclc([5, 5, 5, 5, 5], [5, 5, 5, 5, 5, 5, 5], [5, 2, 2, 2, 2])
    assert score_pclc(short_d).cluster_rule is False
    short_b = pclc([2, 2, 2, 2, 2], [3, 3, 3, 1, 1, 1, 1], [3, 3, 1, 1, 1])
    assert score_pclc(short_b).cluster_rule is False


def test_pclc_cutpoint_43_vs_44_and_configurable():
    base = [2] * 17  # 34
    at_43 = base[:]
    for i in range(9):
        at_43[i] = 3  # 34 + 9 = 43
    at_44 = at_43[:]
    at_44[9] = 3
    assert score_pclc(at_43).total == 43 and score_pclc(at_43).cutpoint_positive is False
    assert score_pclc(at_44).total == 44 and score_pclc(at_44).cutpoint_positive is True
    assert score_pclc(at_44, cutpoint=50).cutpoint_positive is False
    assert score("pclc", at_44, 44).to_dict()["cutpoint_positive"] is True


@pytest.mark.parametrize("answers, message", [
    ([0] * 7, "expected 8 items, got 7"),
    ([0] * 7 + [4], "item 8 must be in 0..3, got 4"),
    ([0] * 7 + [-1], "item 8 must be in 0..3, got -1"),
    ([0] * 7 + [1.5], "item 8 must be an integer"),
    ([0] * 7 + [math.nan], "item 8 must be an integer"),
    ([0] * 7 + ["2"], "item 8 must be an integer"),
    ("01234567", "answers must be a list"),
])
def test_phq8_bad_input(answers, message):
    with pytest.raises(ScoringError, match=message):
        score_phq8(answers)


def test_pclc_bad_input_and_unknown_instrument():
    with pytest.raises(ScoringError, match="item 1 must be in 1..5, got 0"):
        score_pclc([0] + [1] * 16)
    with pytest.raises(ScoringError, match="unknown instrument 'bdi'"):
        score("bdi", [0] * 21)
    with pytest.raises(ScoringError, match="cutpoint must be an integer in 0..24"):
        score_phq8([0] * 8, cutpoint=30)


def test_incomplete_is_reported_not_scored_and_prorating_is_explicit():
    partial = [1, 1, 1, 1, 1, 1, 1, None]
    result = score_phq8(partial)
    assert result.complete is False and result.total is None and result.positive is None
    assert result.missing == (8,)
    prorated = score_phq8(partial, prorate=True)
    assert prorated.prorated and prorated.total == 8 and prorated.complete is False
    with pytest.raises(ScoringError, match="too many missing items to prorate"):
        score_phq8([1, 1, 1, 1, 1, None, None, None], prorate=True)
    # A cluster rule already met on the answered items is reported even when incomplete.
    partial_pclc = pclc([3, 1, 1, 1, 1], [3, 3, 3, 1, 1, 1, 1], [3, 3, 1, 1, None])
    assert score_pclc(partial_pclc).cluster_rule is True and score_pclc(partial_pclc).total is None
