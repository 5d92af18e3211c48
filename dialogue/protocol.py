"""The interview protocol, defined once and applied by every mode that runs an interview: the text
interview (``dialogue.interview``), the Gymnasium environment and its batched core, the closed-loop
session on the twin, and the videos.

What it fixes:

* the items and their order (PHQ-8 1-8, then PCL-C 1-17) and what the robot says for each: the
  instrument's time frame and the verbatim item (``question``), at ``ROBOT_WORDS_PER_S``;
* the clarification rule (``needs_clarification``, vectorised: the batched interview calls it
  over patients, a single interview over one) and the vetted clarification worded for the item's
  scale (``clarification``);
* crisis handling: risk language in anything the patient said stops probing, the robot speaks a
  de-escalation line, the session is flagged for a clinician and the screening ends;
* the audit log: every decision with its reason (``Protocol.log``).

Probes chosen by value of information are the text interview's (``dialogue.interview``); the
timing decision problem has no probe exchange, and the closed-loop session says so in its log.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dialogue import safety
from dialogue.instruments import PCLC, PHQ8, Item, get_instrument

ITEMS: tuple[Item, ...] = PHQ8.items + PCLC.items  # 8 + 17, the order every mode asks them in
N_ITEMS = len(ITEMS)
# The robot reads at about 150 words a minute (assumption).
ROBOT_WORDS_PER_S = 2.5
# Clarification wording per scale, tried in this order (the PHQ-8 is rated by days, the PCL-C by
# how much the symptom bothered the person; read_options fits both).
CLARIFICATION_ORDER = {"phq8": ("count_days", "read_options", "closest_option", "repeat_question"),
                       "pclc": ("rate_intensity", "read_options", "closest_option", "repeat_question")}


@dataclass(frozen=True)
class InterviewConfig:
    clarify_below: float = 0.6  # ask for clarification when confidence is under this
    max_clarifications_per_item: int = 1
    probe_min_value: float = 0.04  # expected shift of P(positive) a probe must promise
    max_probes_per_item: int = 1  # the per-topic dwell cap
    max_probes_total: int = 6
    time_budget_s: float = 1500.0  # no probes once the interview has run this long
    phq8_cutpoint: int = 10
    pclc_cutpoint: int = 44
    end_on_crisis: bool = True  # hand over to a clinician rather than continue the screening
    max_items: int | None = None  # stop after this many items (short demos); None asks all 25

    def __post_init__(self) -> None:
        for name in ("clarify_below", "probe_min_value"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1]")
        for name in ("max_clarifications_per_item", "max_probes_per_item", "max_probes_total"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0")
        if not self.time_budget_s > 0:
            raise ValueError("time_budget_s must be > 0")


DEFAULT = InterviewConfig()


def item_key(item: Item) -> str:
    return f"{item.instrument}:{item.number}"


def question(item: Item) -> str:
    """What the robot says for ``item`` in every mode."""
    return get_instrument(item.instrument).question(item)


def speech_s(text: str) -> float:
    """How long the robot takes to say ``text``."""
    return len(text.split()) / ROBOT_WORDS_PER_S


def clarification(item: Item, asked: int = 0) -> safety.Probe:
    """The vetted clarification for ``item`` after ``asked`` earlier ones, worded for its scale."""
    order = CLARIFICATION_ORDER[item.instrument]
    return safety.render_probe(order[asked % len(order)], item)


def needs_clarification(confidence, asked, stopped=False, config: InterviewConfig = DEFAULT) -> np.ndarray:
    """Ask again where the interpreter is less sure than ``clarify_below``, fewer than the cap have
    been asked for the item, and probing has not stopped (crisis). Arrays broadcast together."""
    return ((np.asarray(confidence, float) < config.clarify_below)
            & (np.asarray(asked) < config.max_clarifications_per_item) & ~np.asarray(stopped, bool))


# Per item, for the event level: how long the question and the first clarification take.
QUESTION_S = np.array([speech_s(question(item)) for item in ITEMS])
CLARIFY_S = np.array([speech_s(clarification(item).text) for item in ITEMS])


class Protocol:
    """One interview's protocol state and audit log (``audit``: dicts with ``t_s``, ``kind``,
    ``reason`` and, where an item is concerned, ``item``)."""

    def __init__(self, config: InterviewConfig = DEFAULT) -> None:
        self.config = config
        self.audit: list[dict] = []
        self.safety_events: list[dict] = []
        self.probing_stopped = False
        self.ended_early = False

    def log(self, kind: str, reason: str, t_s: float, item: Item | None = None, **fields) -> None:
        entry = {"t_s": round(float(t_s), 3), "kind": kind, "reason": reason}
        if item is not None:
            entry["item"] = item_key(item)
        entry.update(fields)
        self.audit.append(entry)

    def clarify(self, item: Item, confidence: float, asked: int, t_s: float) -> safety.Probe | None:
        """The clarification decision for one answer, logged with its reason: the vetted prompt to
        say, or None (confident enough, cap reached, probing stopped, or vetting failed)."""
        cfg = self.config
        if not bool(needs_clarification(confidence, asked, self.probing_stopped, cfg)):
            if self.probing_stopped:
                reason = "probing stopped after risk language"
            elif confidence >= cfg.clarify_below:
                reason = f"confidence {confidence:.2f} >= {cfg.clarify_below}"
            else:
                reason = f"clarification cap {cfg.max_clarifications_per_item} reached"
            self.log("accept", reason, t_s, item, confidence=round(float(confidence), 4))
            return None
        probe = clarification(item, asked)
        if not safety.vet_probe(probe):
            self.log("clarification_rejected", "clarification failed the whitelist check", t_s, item,
                     robot=probe.text)
            return None
        self.log("clarify_decision", f"confidence {confidence:.2f} < {cfg.clarify_below}", t_s, item,
                 template=probe.template_id, robot=probe.text)
        return probe

    def listen(self, item: Item, said: str, t_s: float, also: tuple[str, ...] = ()) -> str | None:
        """Safety listens to everything the patient said (overlap included) and returns the line to
        say, or None. ``also``: parts of ``said`` to read on their own as well (a statement the
        patient added to the answer); the most severe reading stands. Crisis tier: probing stops, the de-escalation line, a clinician now, and the
        screening ends. Possible-risk tier: probing stops, an acknowledgement, the session is flagged
        for clinician review, and the interview continues with care."""
        risk = safety.most_severe((said, *(a for a in also if a)))
        if not risk.flagged:
            return None
        n = len(self.safety_events)
        line = safety.deescalation_line(n) if risk.crisis else safety.care_line(n)
        self.safety_events.append({"t_s": round(float(t_s), 3), "item": item_key(item), "tier": risk.tier,
                                   "category": risk.category, "matches": list(risk.matches),
                                   "concepts": list(risk.concepts), "p_risk": round(risk.p_risk, 4),
                                   "evidence": list(risk.evidence), "response": line,
                                   "flagged_for_clinician": True, "screening_ended": bool(
                                       risk.crisis and self.config.end_on_crisis)})
        self.probing_stopped = True
        explained = {"category": risk.category, "matches": list(risk.matches), "concepts": list(risk.concepts),
                     "p_risk": round(risk.p_risk, 4), "evidence": list(risk.evidence), "why": risk.explain()}
        if risk.crisis:
            self.log("crisis", "crisis language detected: probing stopped", t_s, item, **explained)
            self.log("deescalate", "de-escalation template spoken", t_s, item, robot=line)
            self.log("flag_clinician", "session flagged for clinician review: handed over to a clinician", t_s, item)
            if self.config.end_on_crisis:
                self.ended_early = True
        else:
            self.log("possible_risk", "possible risk language: probing stopped, the interview continues with care",
                     t_s, item, **explained)
            self.log("acknowledge", "acknowledgement template spoken", t_s, item, robot=line)
            self.log("flag_clinician", "session flagged for clinician review: possible risk", t_s, item)
        return line

    def skip(self, item: Item, t_s: float) -> None:
        self.log("skip", "interview handed over to a clinician after crisis language", t_s, item)

    def end(self, t_s: float) -> None:
        self.log("end", "ended early for safety: screening ended" if self.ended_early else "all items done", t_s)


# result.json of an interview, in every mode that writes one (docs/result_json.md).
RESULT_FORMAT = "ameca-sim/interview-result/1"


def result_record(mode: str, patient: str, seed: int, policy: str | None, items: list[dict], screening: dict,
                  safety_events: list[dict], ended_early: bool, duration_s: float, extra: dict) -> dict:
    """The one ``result.json`` layout: what every mode gives (``format``, ``mode``, the patient,
    the seed, the policy, ``items_asked``, ``ended_early``, ``screening`` per instrument as
    ``dialogue.instruments.verdict``, ``items`` with one entry per item in the order asked,
    ``safety_events``, ``duration_s``), then the mode's own fields (``extra``)."""
    if mode not in ("text", "closed_loop"):
        raise ValueError(f"result_record: unknown mode {mode!r}")
    asked = sum(bool(i.get("asked")) for i in items)
    return {"format": RESULT_FORMAT, "mode": mode, "patient": patient, "seed": int(seed), "policy": policy,
            "items_asked": asked, "ended_early": bool(ended_early), "screening": screening, "items": items,
            "safety_events": safety_events, "duration_s": round(float(duration_s), 3), **extra}


def incomplete_reason(ended_early: bool) -> str | None:
    return "a crisis handed the interview to a clinician" if ended_early else None


def describe_event(event: dict) -> str:
    """One line for a person reading a safety event."""
    where = f"{event['category']} at {event['item']}"
    if event.get("tier") == "crisis":
        ended = "; screening ended" if event.get("screening_ended", True) else ""
        return f"crisis: {where}: de-escalated, handed over to a clinician{ended}"
    return f"possible risk: {where}: acknowledged, flagged for clinician review; the interview went on"
