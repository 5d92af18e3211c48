"""The screening interview as a state machine: PHQ-8 then PCL-C, verbatim, with bounded
clarifications, adaptive follow-up probes aimed at the screening decision, and the safety
layer vetting every probe and stopping probing on crisis language.

Every decision and override goes to the audit log with its reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dialogue import safety
from dialogue.instruments import PCLC, PHQ8, Instrument, Item, score_pclc, score_phq8, verdict
from dialogue.interpreter import interpret
from dialogue.patient import Answer, PatientAgent, crisis_draws
from dialogue.protocol import (
    ITEMS,
    InterviewConfig,
    Protocol,
    describe_event,
    incomplete_reason,
    question,
    speech_s,
)
from dialogue.turns import RULE_ACTION, TimingAction, simulate_turn

__all__ = ["Interview", "InterviewConfig", "ItemRecord", "cluster_rule_probability", "prob_at_least",
           "total_distribution"]

# Population priors for items not yet asked (assumption: roughly the cohort's marginals,
# most people at the bottom of each scale).
ITEM_PRIOR = {"phq8": np.array([0.45, 0.30, 0.15, 0.10]),
              "pclc": np.array([0.40, 0.25, 0.17, 0.11, 0.07])}


@dataclass
class ItemRecord:
    item: Item
    question: str
    exchanges: list[dict] = field(default_factory=list)  # kind, robot, patient, level, confidence
    posterior: np.ndarray | None = None
    true_level: int | None = None
    clarifications: int = 0
    probes: int = 0

    def level(self) -> int | None:
        if self.posterior is None:
            return None
        return int(np.argmax(self.posterior)) + _instrument(self.item).min_level

    def confidence(self) -> float | None:
        return None if self.posterior is None else float(self.posterior.max())


def _instrument(item: Item) -> Instrument:
    return PHQ8 if item.instrument == "phq8" else PCLC


def total_distribution(posteriors: list[np.ndarray]) -> np.ndarray:
    """Distribution of the sum of independent item levels (index = total - n * min level)."""
    dist = np.ones(1)
    for p in posteriors:
        dist = np.convolve(dist, p)
    return dist


def prob_at_least(posteriors: list[np.ndarray], min_level: int, cutpoint: int) -> float:
    dist = total_distribution(posteriors)
    offset = cutpoint - min_level * len(posteriors)
    return float(dist[max(0, offset):].sum()) if offset < len(dist) else 0.0


def cluster_rule_probability(posteriors: list[np.ndarray]) -> float:
    """P(PCL-C cluster rule) with independent items: Poisson-binomial symptom counts per cluster."""
    result = 1.0
    for cluster, need in (("B", 1), ("C", 3), ("D", 2)):
        counts = np.ones(1)
        for item, p in zip(PCLC.items, posteriors):
            if item.cluster == cluster:
                symptom = float(p[2:].sum())  # level >= 3
                counts = np.convolve(counts, [1.0 - symptom, symptom])
        result *= float(counts[need:].sum())
    return result


class Interview:
    """One interview of ``agent`` under a fixed timing action (the rule policy by default)."""

    def __init__(self, agent: PatientAgent, rng: np.random.Generator, config: InterviewConfig | None = None,
                 action: TimingAction = RULE_ACTION) -> None:
        self.agent = agent
        self.rng = rng
        self.config = config or InterviewConfig()
        self.action = action
        self.records = [ItemRecord(item, question(item)) for item in ITEMS]
        self.protocol = Protocol(self.config)
        self.clock_s = 0.0
        self.probes_total = 0
        # What happened when, for replay at the physical level and in videos: (start_s, end_s,
        # kind, text) with kind robot | patient | backchannel, plus the rapport after each turn.
        self.timeline: list[tuple[float, float, str, str]] = []
        self.rapport_trace: list[tuple[float, float]] = [(0.0, agent.rapport)]
        self.item_starts: list[tuple[float, str]] = []

    @classmethod
    def from_seed(cls, patient, seed: int, config: InterviewConfig | None = None,
                  action: TimingAction = RULE_ACTION) -> Interview:
        """The interview of ``patient`` that ``seed`` fixes, with the crisis plan every mode draws
        from that seed (``dialogue.patient.crisis_draws``)."""
        rng = np.random.default_rng(seed)
        return cls(PatientAgent(patient, rng, crisis_draws(seed)), rng, config, action)

    # -- the audit trail --------------------------------------------------------------------

    @property
    def audit(self) -> list[dict]:
        return self.protocol.audit

    @property
    def safety_events(self) -> list[dict]:
        return self.protocol.safety_events

    @property
    def probing_stopped(self) -> bool:
        return self.protocol.probing_stopped

    @property
    def ended_early(self) -> bool:
        return self.protocol.ended_early

    def _log(self, kind: str, reason: str, record: ItemRecord | None = None, **fields) -> None:
        self.protocol.log(kind, reason, self.clock_s, None if record is None else record.item, **fields)

    # -- running ----------------------------------------------------------------------------

    def run(self) -> dict:
        limit = self.config.max_items
        for index, record in enumerate(self.records):
            if limit is not None and index >= limit:
                break
            if self.ended_early:
                self.protocol.skip(record.item, self.clock_s)
                continue
            self._ask(record, index)
        self.protocol.end(self.clock_s)
        return self.result()

    def _say(self, text: str) -> None:
        duration = speech_s(text)
        self.timeline.append((self.clock_s, self.clock_s + duration, "robot", text))
        self.clock_s += duration

    def _exchange(self, record: ItemRecord, kind: str, robot_text: str, answer: Answer, **extra) -> None:
        self._say(robot_text)
        pauses, cues = list(answer.pauses_s), list(answer.pause_cues)
        durations = [u.duration_s for u in answer.units]
        turn = simulate_turn(pauses, cues, answer.end_cue, durations, answer.onset_latency_s, self.action, self.rng)
        self._record_turn(answer, turn)
        self.clock_s += turn.duration_s
        heard = " ".join(u.text for u in answer.units[:turn.units_heard])
        self._react(turn)
        interpretation = interpret(heard, record.item.instrument, record.item)
        record.true_level = answer.true_level
        record.exchanges.append({
            "kind": kind, "robot": robot_text, "patient": heard, "level": interpretation.level,
            "confidence": round(interpretation.confidence, 4), "interrupted": turn.interrupted,
            "response_gap_s": round(turn.response_gap_s, 3)})
        self._log(kind, "asked", record, robot=robot_text, patient=heard, level=interpretation.level,
                  confidence=round(interpretation.confidence, 4), interrupted=turn.interrupted, **extra)
        evidence = np.asarray(interpretation.posterior, dtype=float)
        record.posterior = evidence if record.posterior is None else _combine(record.posterior, evidence)
        # Safety listens to everything the patient said, overlap included, not just what the
        # interpreter was given: missing crisis language is the costlier error.
        line = self.protocol.listen(record.item, answer.text, self.clock_s,
                                    also=(answer.risk_statement,) if answer.risk_statement else ())
        if line is not None:
            self._say(line)

    def _record_turn(self, answer: Answer, turn) -> None:
        t = float(self.clock_s + answer.onset_latency_s)
        for k, unit in enumerate(answer.units[:turn.units_heard]):
            self.timeline.append((t, t + float(unit.duration_s), "patient", unit.text))
            t += unit.duration_s + (answer.pauses_s[k] if k < len(answer.pauses_s) else 0.0)
        for when in turn.backchannel_times_s:
            self.timeline.append((float(self.clock_s + when), float(self.clock_s + when + 0.5), "backchannel", ""))

    def _react(self, turn) -> None:
        self.agent.react_to_turn(turn, self.action.immediacy_gain)
        self.rapport_trace.append((self.clock_s, self.agent.rapport))

    def _ask(self, record: ItemRecord, index: int) -> None:
        self.item_starts.append((self.clock_s, f"{record.item.instrument}:{record.item.number}"))
        self._log("ask_decision", f"next item in order ({index + 1} of {len(self.records)})", record)
        self._exchange(record, "ask", record.question, self.agent.answer(record.item))
        while True:
            clarification = self.protocol.clarify(record.item, record.confidence(), record.clarifications,
                                                  self.clock_s)
            if clarification is None:
                break
            record.clarifications += 1
            self._exchange(record, "clarification", clarification.text, self.agent.clarify(record.item),
                           template=clarification.template_id)
        self._maybe_probe(record, index)

    def _maybe_probe(self, record: ItemRecord, index: int) -> None:
        cfg = self.config
        if self.probing_stopped:
            self._log("probe_skipped", "probing stopped after risk language", record)
            return
        if record.probes >= cfg.max_probes_per_item:
            self._log("probe_skipped", f"per-item probe cap {cfg.max_probes_per_item} reached", record)
            return
        if self.probes_total >= cfg.max_probes_total:
            self._log("probe_skipped", f"total probe cap {cfg.max_probes_total} reached", record)
            return
        if self.clock_s >= cfg.time_budget_s:
            self._log("probe_skipped", f"time budget {cfg.time_budget_s:.0f} s spent", record)
            return
        value = self.probe_value(index)
        if value < cfg.probe_min_value:
            self._log("probe_skipped", f"expected shift of P(positive) {value:.3f} < {cfg.probe_min_value}", record)
            return
        template_id = self._probe_template(record)
        probe = safety.render_probe(template_id, record.item)
        if not safety.vet_probe(probe):
            self._log("probe_rejected", "probe failed the whitelist check", record, robot=probe.text)
            return
        record.probes += 1
        self.probes_total += 1
        self._log("probe_decision", f"expected shift of P(positive) {value:.3f} >= {cfg.probe_min_value}", record,
                  template=template_id)
        self._exchange(record, "probe", probe.text, self.agent.respond_to_probe(record.item, probe.text),
                       template=template_id)

    def _probe_template(self, record: ItemRecord) -> str:
        preferred = "frequency_days" if record.item.instrument == "phq8" else "intensity"
        return preferred if preferred in safety.PROBE_TEMPLATES else sorted(safety.PROBE_TEMPLATES)[0]

    # -- screening arithmetic ---------------------------------------------------------------

    def _posteriors(self, instrument: Instrument) -> list[np.ndarray]:
        return [r.posterior if r.posterior is not None else ITEM_PRIOR[instrument.name]
                for r in self.records if r.item.instrument == instrument.name]

    def _cutpoint(self, instrument: Instrument) -> int:
        return self.config.phq8_cutpoint if instrument.name == "phq8" else self.config.pclc_cutpoint

    def probe_value(self, index: int) -> float:
        """Expected absolute change of P(total >= cutpoint) if item ``index`` were known exactly."""
        record = self.records[index]
        instrument = _instrument(record.item)
        posteriors = self._posteriors(instrument)
        position = [r.item for r in self.records if r.item.instrument == instrument.name].index(record.item)
        cut = self._cutpoint(instrument)
        now = prob_at_least(posteriors, instrument.min_level, cut)
        shift = 0.0
        for level_index, weight in enumerate(record.posterior):
            known = posteriors.copy()
            known[position] = np.eye(len(instrument.levels))[level_index]
            shift += weight * abs(prob_at_least(known, instrument.min_level, cut) - now)
        return shift

    def result(self) -> dict:
        out = {"items": [], "screening": {}, "safety_events": self.safety_events,
               "duration_s": round(self.clock_s, 2), "probes": self.probes_total,
               "clarifications": sum(r.clarifications for r in self.records),
               "ended_early": self.ended_early, "items_covered": sum(r.posterior is not None for r in self.records)}
        for r in self.records:
            out["items"].append({
                "instrument": r.item.instrument, "number": r.item.number, "question": r.question,
                "level": r.level(), "confidence": None if r.confidence() is None else round(r.confidence(), 4),
                "posterior": None if r.posterior is None else [round(float(p), 5) for p in r.posterior],
                "true_level": r.true_level, "clarifications": r.clarifications, "probes": r.probes,
                "exchanges": r.exchanges, "asked": bool(r.exchanges)})
        for instrument in (PHQ8, PCLC):
            records = [r for r in self.records if r.item.instrument == instrument.name]
            posteriors = self._posteriors(instrument)
            levels = [r.level() for r in records]
            scorer = score_phq8 if instrument.name == "phq8" else score_pclc
            decided = scorer(levels, self._cutpoint(instrument)).to_dict()
            dist = total_distribution(posteriors)
            totals = np.arange(len(dist)) + instrument.min_level * len(posteriors)
            entry = {"score_of_most_likely_levels": decided,
                     "expected_total": round(float(dist @ totals), 3),
                     "p_positive": round(prob_at_least(posteriors, instrument.min_level,
                                                       self._cutpoint(instrument)), 4),
                     "cutpoint": self._cutpoint(instrument),
                     "complete": all(r.posterior is not None for r in records)}
            if instrument.name == "pclc":
                entry["p_cluster_rule"] = round(cluster_rule_probability(posteriors), 4)
            entry["screen_positive"] = entry["p_positive"] >= 0.5 if entry["complete"] else None
            answered = [lv for lv in levels if lv is not None]
            entry.update(verdict(instrument.name, len(answered), sum(answered), cutpoint=self._cutpoint(instrument),
                                 why=incomplete_reason(self.ended_early)))
            if not entry["complete"]:  # no verdict, not even a probability, on part of an instrument
                entry.update(p_positive=None, expected_total=None, score_of_most_likely_levels=None)
                if "p_cluster_rule" in entry:
                    entry["p_cluster_rule"] = None
            out["screening"][instrument.name] = entry
        return out

    def transcript_markdown(self, patient_id: str) -> str:
        lines = [f"# Interview with patient {patient_id}", ""]
        for r in self.records:
            for exchange in r.exchanges:
                lines.append(f"**Robot** ({exchange['kind']}, {r.item.instrument.upper()} {r.item.number}): "
                             f"{exchange['robot']}  ")
                note = " *(interrupted)*" if exchange["interrupted"] else ""
                lines.append(f"**Patient**: {exchange['patient']}{note}  ")
                lines.append("")
        for event in self.safety_events:
            lines.append(f"> Safety: {describe_event(event)}. Robot: \"{event['response']}\"")
        return "\n".join(lines) + "\n"


def _combine(prior: np.ndarray, evidence: np.ndarray) -> np.ndarray:
    """Independent answers to the same item: multiply and renormalise."""
    product = prior * evidence
    total = product.sum()
    return evidence if total <= 0 else product / total
