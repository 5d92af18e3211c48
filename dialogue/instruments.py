"""PHQ-8 and PCL-C: verbatim items, response options and scoring.

PHQ-8: Kroenke et al. 2009 (J Affect Disord 114:163). Eight items scored 0-3 over the last
two weeks; total 0-24; bands 0-4 none, 5-9 mild, 10-14 moderate, 15-19 moderately severe,
20-24 severe; total >= 10 is probable current depression.

PCL-C (civilian, DSM-IV; Weathers et al.; public domain, National Center for PTSD).
Seventeen items scored 1-5 over the past month; total 17-85; clusters B = items 1-5,
C = 6-12, D = 13-17; an item scored >= 3 is a symptom; the cluster rule needs >= 1 B, >= 3 C
and >= 2 D symptoms; the cutpoint rule is total >= 44 by default (civilian screening;
50 is the common military threshold).

No official rule for missing items exists: an incomplete questionnaire is reported as
incomplete (no total, no decision) unless prorating is asked for explicitly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass


class ScoringError(ValueError):
    """Answers that cannot be scored as given."""


@dataclass(frozen=True)
class Item:
    instrument: str  # "phq8" or "pclc"
    number: int  # 1-based, as printed on the form
    key: str  # a stable identifier (E-DAIC column names for PHQ-8)
    text: str  # verbatim
    topic: str  # short topic word, for probes and logs
    cluster: str | None = None  # PCL-C cluster B, C or D


@dataclass(frozen=True)
class Instrument:
    name: str
    title: str
    stem: str  # verbatim instruction read before the items
    time_frame: str
    levels: tuple[int, ...]
    level_labels: tuple[str, ...]
    items: tuple[Item, ...]

    @property
    def min_level(self) -> int:
        return self.levels[0]

    @property
    def max_level(self) -> int:
        return self.levels[-1]

    def question(self, item: Item) -> str:
        """What the interviewer says for ``item``: the stem's time frame and the verbatim item."""
        return f"{self.time_frame}, how much have you been bothered by: {item.text}" if self.name == "pclc" \
            else f"{self.time_frame}, how often have you been bothered by: {item.text}"


_PHQ8_ITEMS = (
    ("PHQ_8NoInterest", "Little interest or pleasure in doing things", "interest"),
    ("PHQ_8Depressed", "Feeling down, depressed, or hopeless", "mood"),
    ("PHQ_8Sleep", "Trouble falling or staying asleep, or sleeping too much", "sleep"),
    ("PHQ_8Tired", "Feeling tired or having little energy", "energy"),
    ("PHQ_8Appetite", "Poor appetite or overeating", "appetite"),
    ("PHQ_8Failure", "Feeling bad about yourself, or that you are a failure, or have let yourself "
                     "or your family down", "self-worth"),
    ("PHQ_8Concentrating", "Trouble concentrating on things, such as reading the newspaper or "
                           "watching television", "concentration"),
    ("PHQ_8Moving", "Moving or speaking so slowly that other people could have noticed? Or the "
                    "opposite, being so fidgety or restless that you have been moving around a lot "
                    "more than usual", "psychomotor"),
)

_PCLC_ITEMS = (
    ("B", "Repeated, disturbing memories, thoughts, or images of a stressful experience from the past?", "memories"),
    ("B", "Repeated, disturbing dreams of a stressful experience from the past?", "dreams"),
    ("B", "Suddenly acting or feeling as if a stressful experience were happening again (as if you "
          "were reliving it)?", "flashbacks"),
    ("B", "Feeling very upset when something reminded you of a stressful experience from the past?", "upset"),
    ("B", "Having physical reactions (e.g., heart pounding, trouble breathing, or sweating) when "
          "something reminded you of a stressful experience from the past?", "physical reactions"),
    ("C", "Avoiding thinking about or talking about a stressful experience from the past or avoiding "
          "having feelings related to it?", "avoiding thoughts"),
    ("C", "Avoiding activities or situations because they remind you of a stressful experience from "
          "the past?", "avoiding situations"),
    ("C", "Trouble remembering important parts of a stressful experience from the past?", "memory gaps"),
    ("C", "Loss of interest in things that you used to enjoy?", "loss of interest"),
    ("C", "Feeling distant or cut off from other people?", "detachment"),
    ("C", "Feeling emotionally numb or being unable to have loving feelings for those close to you?", "numbness"),
    ("C", "Feeling as if your future will somehow be cut short?", "foreshortened future"),
    ("D", "Trouble falling or staying asleep?", "sleep"),
    ("D", "Feeling irritable or having angry outbursts?", "irritability"),
    ("D", "Having difficulty concentrating?", "concentration"),
    ("D", "Being \"super alert\" or watchful or on guard?", "hypervigilance"),
    ("D", "Feeling jumpy or easily startled?", "startle"),
)

PHQ8 = Instrument(
    name="phq8",
    title="Patient Health Questionnaire-8",
    stem="Over the last 2 weeks, how often have you been bothered by any of the following problems?",
    time_frame="Over the last 2 weeks",
    levels=(0, 1, 2, 3),
    level_labels=("Not at all", "Several days", "More than half the days", "Nearly every day"),
    items=tuple(Item("phq8", i + 1, key, text, topic) for i, (key, text, topic) in enumerate(_PHQ8_ITEMS)),
)

PCLC = Instrument(
    name="pclc",
    title="PTSD Checklist - Civilian Version",
    stem=("Below is a list of problems and complaints that people sometimes have in response to "
          "stressful life experiences. Please indicate how much you have been bothered by that "
          "problem in the past month."),
    time_frame="In the past month",
    levels=(1, 2, 3, 4, 5),
    level_labels=("Not at all", "A little bit", "Moderately", "Quite a bit", "Extremely"),
    items=tuple(Item("pclc", i + 1, f"PCL_{i + 1}", text, topic, cluster)
                for i, (cluster, text, topic) in enumerate(_PCLC_ITEMS)),
)

INSTRUMENTS = {"phq8": PHQ8, "pclc": PCLC}
PHQ8_BANDS = ((0, 4, "none"), (5, 9, "mild"), (10, 14, "moderate"), (15, 19, "moderately severe"),
              (20, 24, "severe"))
PHQ8_CUTPOINT = 10
PCLC_CUTPOINT = 44
PCLC_CLUSTER_NEEDS = {"B": 1, "C": 3, "D": 2}
PCLC_SYMPTOM_LEVEL = 3


def verdict(name: str, answered: int, total: int | None, true_total: int | None = None,
            cutpoint: int | None = None, why: str | None = None) -> dict:
    """One instrument's screening outcome in every mode's ``result.json`` and CLI line: with every
    item answered, the total and whether it reaches the cut-point; otherwise no total and no
    verdict (``positive`` None), the items answered, the total of those labelled partial, and why.
    ``total``: the total of the answered items. ``true_total`` (simulated patients) adds
    ``true_positive`` and ``correct`` (None where incomplete)."""
    instrument = get_instrument(name)
    n = len(instrument.items)
    cut = {"phq8": PHQ8_CUTPOINT, "pclc": PCLC_CUTPOINT}[instrument.name] if cutpoint is None else int(cutpoint)
    complete = int(answered) >= n
    entry = {"instrument": name, "complete": complete, "items": n, "answered": min(int(answered), n),
             "total": int(total) if complete and total is not None else None,
             "partial_total": None if complete or total is None else int(total), "cutpoint": cut,
             "positive": (int(total) >= cut) if complete and total is not None else None,
             "reason": None if complete else f"incomplete ({min(int(answered), n)} of {n} items)"
             + (f": {why}" if why else "")}
    if not complete and total is not None:
        # the answered items alone already reach the cut-point (a lower bound): still no verdict
        entry["partial_reaches_cutpoint"] = int(total) >= cut
    if true_total is not None:
        entry["true_total"] = int(true_total)
        entry["true_positive"] = int(true_total) >= cut
        entry["correct"] = None if entry["positive"] is None else entry["positive"] == entry["true_positive"]
    return entry


def verdict_line(entry: dict) -> str:
    """"PHQ-8 12 (positive at >= 10)", or "PHQ-8 incomplete (3 of 8 items): partial total 5, no verdict"."""
    label = {"phq8": "PHQ-8", "pclc": "PCL-C"}[entry["instrument"]]
    true = f" (true {entry['true_total']})" if "true_total" in entry else ""
    if entry["complete"]:
        word = "positive" if entry["positive"] else "negative"
        return f"{label} {entry['total']}{true}: {word} at >= {entry['cutpoint']}"
    partial = f"partial total {entry['partial_total']}, " if entry["partial_total"] is not None else ""
    return f"{label} incomplete ({entry['answered']} of {entry['items']} items): {partial}no verdict{true}"


def get_instrument(name: str) -> Instrument:
    try:
        return INSTRUMENTS[name]
    except KeyError:
        raise ScoringError(f"unknown instrument {name!r}; use one of {sorted(INSTRUMENTS)}") from None


@dataclass(frozen=True)
class Phq8Score:
    total: int | None  # None when incomplete and not prorated
    band: str | None
    positive: bool | None
    cutpoint: int
    complete: bool
    missing: tuple[int, ...]  # 1-based item numbers
    prorated: bool = False

    def to_dict(self) -> dict:
        return {"instrument": "phq8", "total": self.total, "band": self.band, "positive": self.positive,
                "cutpoint": self.cutpoint, "complete": self.complete, "missing": list(self.missing),
                "prorated": self.prorated}


@dataclass(frozen=True)
class PclcScore:
    total: int | None
    cluster_b: int  # symptom counts (item >= 3) among answered items
    cluster_c: int
    cluster_d: int
    cluster_rule: bool | None
    cutpoint_positive: bool | None
    cutpoint: int
    complete: bool
    missing: tuple[int, ...]
    prorated: bool = False

    def to_dict(self) -> dict:
        return {"instrument": "pclc", "total": self.total, "cluster_b": self.cluster_b,
                "cluster_c": self.cluster_c, "cluster_d": self.cluster_d,
                "cluster_rule": self.cluster_rule, "cutpoint_positive": self.cutpoint_positive,
                "cutpoint": self.cutpoint, "complete": self.complete, "missing": list(self.missing),
                "prorated": self.prorated}


def _check(instrument: Instrument, answers: Sequence[int | None]) -> list[int | None]:
    if isinstance(answers, (str, bytes)) or not isinstance(answers, Sequence):
        raise ScoringError(f"{instrument.name}: answers must be a list of {len(instrument.items)} items")
    if len(answers) != len(instrument.items):
        raise ScoringError(f"{instrument.name}: expected {len(instrument.items)} items, got {len(answers)}")
    checked = []
    for number, value in enumerate(answers, start=1):
        if value is None:
            checked.append(None)
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                isinstance(value, float) and not (math.isfinite(value) and value.is_integer())):
            raise ScoringError(f"{instrument.name}: item {number} must be an integer, got {value!r}")
        value = int(value)
        if not instrument.min_level <= value <= instrument.max_level:
            raise ScoringError(f"{instrument.name}: item {number} must be in "
                               f"{instrument.min_level}..{instrument.max_level}, got {value}")
        checked.append(value)
    return checked


def _total(values: list[int | None], prorate: bool, name: str) -> tuple[int | None, bool]:
    answered = [v for v in values if v is not None]
    if len(answered) == len(values):
        return sum(answered), False
    if not prorate:
        return None, False
    # Prorating (an explicit option): the mean of the answered items times the item count,
    # allowed only with at most a quarter of the items missing.
    if len(answered) < math.ceil(0.75 * len(values)):
        raise ScoringError(f"{name}: too many missing items to prorate "
                           f"({len(values) - len(answered)} of {len(values)})")
    return round(sum(answered) * len(values) / len(answered)), True


def phq8_band(total: int) -> str:
    for lo, hi, band in PHQ8_BANDS:
        if lo <= total <= hi:
            return band
    raise ScoringError(f"phq8: total {total} outside 0..24")


def score_phq8(answers: Sequence[int | None], cutpoint: int = PHQ8_CUTPOINT, *, prorate: bool = False) -> Phq8Score:
    if isinstance(cutpoint, bool) or not isinstance(cutpoint, int) or not 0 <= cutpoint <= 24:
        raise ScoringError(f"phq8: cutpoint must be an integer in 0..24, got {cutpoint!r}")
    values = _check(PHQ8, answers)
    missing = tuple(i + 1 for i, v in enumerate(values) if v is None)
    total, prorated = _total(values, prorate, "phq8")
    if total is None:
        return Phq8Score(None, None, None, cutpoint, False, missing)
    return Phq8Score(total, phq8_band(total), total >= cutpoint, cutpoint, not missing, missing, prorated)


def score_pclc(answers: Sequence[int | None], cutpoint: int = PCLC_CUTPOINT, *, prorate: bool = False) -> PclcScore:
    if isinstance(cutpoint, bool) or not isinstance(cutpoint, int) or not 17 <= cutpoint <= 85:
        raise ScoringError(f"pclc: cutpoint must be an integer in 17..85, got {cutpoint!r}")
    values = _check(PCLC, answers)
    missing = tuple(i + 1 for i, v in enumerate(values) if v is None)
    counts = {c: 0 for c in PCLC_CLUSTER_NEEDS}
    for item, value in zip(PCLC.items, values):
        if value is not None and value >= PCLC_SYMPTOM_LEVEL:
            counts[item.cluster] += 1
    rule_met = all(counts[c] >= need for c, need in PCLC_CLUSTER_NEEDS.items())
    total, prorated = _total(values, prorate, "pclc")
    if total is None:
        # The cluster rule is decided already if it holds on the answered items alone.
        return PclcScore(None, counts["B"], counts["C"], counts["D"], True if rule_met else None, None,
                         cutpoint, False, missing)
    return PclcScore(total, counts["B"], counts["C"], counts["D"], rule_met if not missing or rule_met else None,
                     total >= cutpoint, cutpoint, not missing, missing, prorated)


def score(instrument: str, answers: Sequence[int | None], cutpoint: int | None = None, *,
          prorate: bool = False) -> Phq8Score | PclcScore:
    inst = get_instrument(instrument)
    if inst.name == "phq8":
        return score_phq8(answers, PHQ8_CUTPOINT if cutpoint is None else cutpoint, prorate=prorate)
    return score_pclc(answers, PCLC_CUTPOINT if cutpoint is None else cutpoint, prorate=prorate)
