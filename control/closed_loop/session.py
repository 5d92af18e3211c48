"""One screening interview in continuous time: the policy chooses the timing action each turn, the
turn manager adjusts it, the event-level patient (``control.interview.batched``, a batch of one) plays the
turn, and the physical twin executes it at its control rate: gaze on the patient, the question
as speech motion, every backchannel the turn places, the robot's reply after its response gap.

What the twin does feeds back: a backchannel counts as well timed only if the twin's nod actually
lands (the apex of the nod: the neck has risen past half its amplitude and turns back) before the
patient resumes speaking; a late one is mistimed, hurts rapport like any bad backchannel and lowers
backchannel precision. Every other rule is the environment's, so with nominal actuator dynamics
the session and ``AmecaInterview-v0`` agree on the same seed and actions
(``tests/control/test_session.py`` states the tolerance).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from control.interview import answer_bank
from control.interview.batched import InterviewCore, crisis_sentence
from control.interview.problem import ITEMS, N_STEPS, default_cohort, screening_verdicts
from dialogue.cohort import Cohort
from dialogue.patient import MIN_UNIT_S, count_syllables, crisis_draws
from dialogue.protocol import (
    CLARIFY_S,
    QUESTION_S,
    Protocol,
    describe_event,
    incomplete_reason,
    question,
    result_record,
    speech_s,
)
from dialogue.turns import ACTION_HIGH, ACTION_LOW
from twin.runtime import BACKCHANNEL_NOD_AMPLITUDE_RAD, NOD_JOINT

PATIENT_EYES = (1.1, 0.0, 1.17)  # twin.scene's patient eye height and distance
LANDING_WINDOW_S = 1.5  # a nod not landed this long after its command never lands


def slowed_specs(factor: float, joints=(NOD_JOINT,)):
    """The twin's actuator specs with the velocity, acceleration and jerk limits of ``joints``
    divided by ``factor`` (a slow or worn actuator)."""
    import mujoco

    from twin.runtime import default_model_path
    from twin.specs import load_specs

    model = mujoco.MjModel.from_xml_path(str(default_model_path()))
    specs = load_specs(model)
    return model, [dataclasses.replace(s, max_velocity=s.max_velocity / factor,
                                       max_acceleration=s.max_acceleration / factor,
                                       max_jerk=s.max_jerk / factor) if s.name in joints else s for s in specs]


class Session:
    """``policy(obs) -> action`` (5-D) drives one interview with ``patient_id`` (default: drawn
    from ``split`` by ``seed``). ``twin``: a ``twin.runtime.Twin`` (default: nominal, seeded)."""

    def __init__(self, policy: Callable, seed: int = 0, patient_id: str | None = None, cohort: Cohort | None = None,
                 observation: str = "vector", split: str = "train", preference="dirichlet", twin=None,
                 turn_manager=None, uncertainty: Callable | None = None, sensor_noise_rad: float = 0.0,
                 words: bool = False, policy_name: str = "policy"):
        from twin import behaviours as bh
        from twin.runtime import Twin

        self.policy, self.uncertainty, self.manager = policy, uncertainty, turn_manager
        self.seed = int(seed)
        # Encoder noise on the angle the session reads to see a nod land (transfer tests).
        self.sensor_noise_rad = float(sensor_noise_rad)
        self._noise_rng = np.random.default_rng([seed, 7])
        self.cohort = cohort if cohort is not None else default_cohort(276, 0)
        self.core = InterviewCore(1, self.cohort, observation, split, preference)
        self.core.seed([seed])
        index = None if patient_id is None else self.cohort_index(patient_id)
        # The crisis plan of interview `seed`, as the text interview draws it (dialogue.patient).
        self.obs, _ = self.core.start(patient_index=index, crisis_uniforms=crisis_draws(seed))
        self.protocol = Protocol()
        self.protocol.log("config", f"closed loop: {policy_name} times every turn; clarifications and crisis "
                          "handling by the interview protocol; no follow-up probes (the timing decision "
                          "problem has no probe exchange)", 0.0)
        self._deescalation: str | None = None
        self._crisis_sentence: str | None = None
        self.core.landing = self._play_exchange
        self.twin = twin if twin is not None else Twin.create(seed=seed, log_hz=None)
        self._nod = self.twin.index[NOD_JOINT]
        self.twin.schedule(bh.GazeAt(self.twin.time, PATIENT_EYES))
        self.twin.schedule(bh.Idle(self.twin.time, True))
        self.backchannels: list[dict] = []
        self.steps: list[dict] = []
        # What a video needs: (start_s, end_s, kind, text) segments (kind robot | patient | pause |
        # backchannel | backchannel_late), item starts, rapport and wear over time. The patient's
        # words are composed again from the answer bank (safety listens to them); ``words`` also
        # writes them into the transcript.
        self.words = bool(words)
        self.timeline: list[tuple[float, float, str, str]] = []
        self.timeline_items: list[int] = []  # the item (0-24) each timeline segment belongs to
        self.item_starts: list[tuple[float, str]] = []
        self.rapport_trace: list[tuple[float, float]] = [(0.0, float(self.core.rapport[0]))]
        self.wear_trace: list[tuple[float, dict]] = []
        if self.manager is not None:
            self.manager.reset(1)

    def cohort_index(self, patient_id: str) -> int:
        self.cohort.get(patient_id)  # KeyError naming an unknown id
        return self.core.table["index"][patient_id]

    # -- the twin plays one exchange ---------------------------------------------------------------

    def _play_exchange(self, tl: dict) -> np.ndarray:
        lands = tl["rule_lands"].copy()
        item = int(tl["item"][0])
        twin = self.twin
        probe = None
        if tl["exchange"] == 1:  # the protocol's clarification decision, logged with its reason
            probe = self.protocol.clarify(ITEMS[item], float(tl["first_confidence"][0]), 0, twin.time)
            # Safety wins: after risk language the robot asks nothing more, whatever the event level drew.
            if (probe is not None) != bool(tl["mask"][0]) and not self.protocol.probing_stopped:
                raise RuntimeError(f"item {item + 1}: the protocol and the event level disagree on clarifying")
        if not tl["mask"][0] or (tl["exchange"] == 1 and probe is None):  # nothing is said or answered
            return lands
        from twin import behaviours as bh

        if tl["exchange"] == 1:  # the robot asks for precision first
            self._segment(item, twin.time, twin.time + CLARIFY_S[item], "robot", probe.text)
            twin.schedule(bh.Speak(twin.time, CLARIFY_S[item]))
            twin.run(CLARIFY_S[item])
        start = twin.time
        said = self._record_answer(tl, start)
        if tl["exchange"] == 0 and self.core.crisis[0, item]:  # the patient goes on: risk language
            sentence = crisis_sentence(self.core.crisis_phrase[0, item])
            said = f"{said} {sentence}".strip()
            self._crisis_sentence = sentence
        else:
            self._crisis_sentence = None
        if tl["exchange"] == 0:  # safety listens to everything the patient said
            also = (self._crisis_sentence,) if self._crisis_sentence else ()
            self._deescalation = self.protocol.listen(ITEMS[item], said, start + float(tl["duration_s"][0]), also)
        intensity = float(np.clip(tl["action"][0, 4], 0.85, 1.15))  # immediacy gain scales the nod
        pending = []
        for k in np.flatnonzero(tl["backchannel_placed"][0]):
            at = start + float(tl["backchannel_at_s"][0, k])
            twin.schedule(bh.Backchannel(at, ("nod",), intensity))
            pending.append({"k": int(k), "command_s": at, "resume_s": start + float(tl["resume_s"][0, k]),
                            "q0": None, "landed_s": None})
        end = start + float(tl["duration_s"][0])
        for p in pending:  # in time order: bulk-run to the command, then watch the nod tick by tick
            self._run_until(min(p["command_s"], end))
            p["q0"] = self._read_nod()
            half = 0.5 * BACKCHANNEL_NOD_AMPLITUDE_RAD * intensity
            while twin.time < end - 1e-9 and p["landed_s"] is None:
                twin.step()
                rise = self._read_nod() - p["q0"]
                if rise >= half and float(twin.joint_velocities()[self._nod]) <= 0.0:
                    p["landed_s"] = twin.time  # the apex: the head turns back, the nod is seen
                if twin.time > p["command_s"] + LANDING_WINDOW_S:
                    break
        self._run_until(end)
        for p in pending:
            landed = p["landed_s"] if p["landed_s"] is not None else float("inf")
            lands[0, p["k"]] = landed <= p["resume_s"]
            self._segment(item, p["command_s"], p["command_s"] + 0.5,
                          "backchannel" if lands[0, p["k"]] else "backchannel_late", "nod")
            self.backchannels.append({"item": item + 1, "exchange": int(tl["exchange"]),
                                      "command_s": round(p["command_s"], 3), "landed_s": round(landed, 3),
                                      "resume_s": round(p["resume_s"], 3), "lands": bool(lands[0, p["k"]]),
                                      "rule_lands": bool(tl["rule_lands"][0, p["k"]])})
        return lands

    def _segment(self, item: int, start: float, end: float, kind: str, text: str) -> None:
        self.timeline.append((start, end, kind, text))
        self.timeline_items.append(item)

    def _record_answer(self, tl: dict, start: float) -> str:
        """The patient's speech units and pauses of this exchange, in twin time; returns everything
        the patient said (a cut-off unit in full: the patient meant to say it)."""
        item, n_units, heard = int(tl["item"][0]), int(tl["units"][0]), int(tl["units_heard"][0])
        texts = answer_bank.unit_texts(int(tl["cell"][0]), int(tl["entry"][0]), n_units)
        robot = start + float(tl["duration_s"][0])  # the robot's next words
        t0 = start + float(tl["onset_s"][0])
        for j in range(n_units):
            if j == heard:  # cut off: the patient resumes, talks over the robot's start, then yields
                if tl["interrupted"][0]:
                    unit_s = float(tl["durations_s"][0, j])
                    end = min(t0 + unit_s, max(t0, robot) + float(tl["overlap_s"][0]))
                    words = texts[j].split()
                    said = " ".join(words[:max(1, round(len(words) * (end - t0) / unit_s))]) if words else ""
                    self._segment(item, t0, end, "patient", said + " -")
                break
            end = t0 + float(tl["durations_s"][0, j])
            self._segment(item, t0, end, "patient", texts[j])
            if j < n_units - 1:
                t0 = end + float(tl["pauses_s"][0, j])
                self._segment(item, end, t0, "pause", "")
        return " ".join(texts)

    def _life(self) -> float:
        """Life consumed so far, summed over actuators (Miner damage + bearing life fractions);
        records the budget share of each actuator's most used wear mode for the video gauges."""
        from twin.wear import worst_budget_share

        actuators = self.twin.wear.summary()["actuators"]
        self.wear_trace.append((self.twin.time, {name: worst_budget_share(a) for name, a in actuators.items()}))
        return float(sum((a["miner_damage"] or 0.0) + (a["bearing_consumed"] or 0.0) for a in actuators.values()))

    def _read_nod(self) -> float:
        q = float(self.twin.joint_angles()[self._nod])
        return q + self._noise_rng.normal(0.0, self.sensor_noise_rad) if self.sensor_noise_rad > 0 else q

    def _run_until(self, t: float) -> None:
        ticks = round((t - self.twin.time) / self.twin.dt_tick)
        for _ in range(max(ticks, 0)):
            self.twin.step()
        self.twin.flush()

    # -- the interview -------------------------------------------------------------------------------

    def run(self) -> dict:
        from twin import behaviours as bh

        wall = time.perf_counter()
        info: dict = {}
        last_info = None
        total = 0.0
        life = self._life()
        protocol = self.protocol
        for t in range(N_STEPS):
            item = ITEMS[t]
            if protocol.ended_early:
                protocol.skip(item, self.twin.time)
                continue
            action = np.asarray(self.policy(self.obs), float).reshape(1, 5)
            chosen = action.copy()
            if self.manager is not None:
                vector = self.obs["vector"] if isinstance(self.obs, dict) else self.obs
                u = self.uncertainty(self.obs) if self.uncertainty is not None else None
                action = self.manager.adjust(action, vector, u, last_info)
            question_s = float(QUESTION_S[t])
            item_start, life_before, bcs_before = self.twin.time, life, len(self.backchannels)
            self.item_starts.append((item_start, f"{item.instrument}:{item.number}"))
            protocol.log("ask_decision", f"next item in order ({t + 1} of {N_STEPS})", item_start, item,
                         robot=question(item))
            adjusted = "" if np.array_equal(chosen, action) else "; turn manager adjusted it"
            protocol.log("timing", f"the policy's timing action for this turn{adjusted}", item_start, item,
                         action=[round(float(v), 4) for v in np.clip(action[0], ACTION_LOW, ACTION_HIGH)])
            self._segment(t, item_start, item_start + question_s, "robot", question(item))
            self.twin.schedule(bh.Speak(self.twin.time, question_s))
            self.twin.run(question_s)
            self.obs, reward, _, info = self.core.step(action)
            last_info = info
            total += float(reward[0])
            clarified = bool(info["clarification"][0])
            robot_speech_s = question_s + float(CLARIFY_S[t]) * clarified
            if self._deescalation is not None:  # risk: the patient's words, then the robot's safety line
                robot_speech_s += self._hand_over(t)
            self.rapport_trace.append((self.twin.time, float(self.core.rapport[0])))
            self.steps.append({"item": f"{item.instrument}:{item.number}", "reward": float(reward[0]),
                               "metrics": info["metrics"][0].tolist(), "action": info["action"][0].tolist(),
                               "clarification": clarified, "interrupted": bool(info["interrupted"][0]),
                               "crisis": bool(info["crisis"][0]),
                               # what the twin did in this item, for the wear surrogate
                               "duration_s": self.twin.time - item_start, "robot_speech_s": robot_speech_s,
                               "nods": len(self.backchannels) - bcs_before,
                               "life_used": (life := self._life()) - life_before})
        protocol.end(self.twin.time)
        wall = time.perf_counter() - wall
        sim = self.twin.time
        mistimed = [b for b in self.backchannels if not b["lands"]]
        return {"return": total, "steps": self.steps, "backchannels": self.backchannels,
                "mistimed_backchannels": len(mistimed), "late_by_twin": sum(b["rule_lands"] and not b["lands"]
                                                                         for b in self.backchannels),
                "screening": screening_verdicts(info, 0, incomplete_reason(protocol.ended_early)),
                "items": self._items(),
                "ended_early": protocol.ended_early, "items_asked": len(self.steps),
                "safety_events": protocol.safety_events,
                "patient_id": self.cohort.patients[int(self.core.patient[0])].id,
                "simulated_s": sim, "wall_s": wall, "real_time_factor": sim / wall if wall > 0 else float("inf"),
                "wear": self.twin.wear.summary()}

    def _items(self) -> list[dict]:
        """One entry per item: asked or not, and the most likely level with its posterior's maximum."""
        from dialogue.instruments import get_instrument

        post = self.core.posteriors[0]
        out = []
        for t, item in enumerate(ITEMS):
            asked = t < len(self.steps)
            levels = get_instrument(item.instrument).levels
            out.append({"instrument": item.instrument, "number": item.number, "asked": asked,
                        "level": int(levels[int(np.argmax(post[t]))]) if asked else None,
                        "confidence": round(float(np.max(post[t])), 4) if asked else None})
        return out

    def _hand_over(self, t: int) -> float:
        """After risk language: the patient's sentence, then the robot's line on the twin (crisis: the
        de-escalation line, the screening ends and a clinician takes over; possible risk: the
        acknowledgement, and the interview goes on). Returns the robot's speech time."""
        from twin import behaviours as bh

        twin, line = self.twin, self._deescalation
        if self._crisis_sentence is not None:
            sentence = self._crisis_sentence
            rate = float(self.core.P["rate"][0])
            said_s = max(count_syllables(sentence) / rate, MIN_UNIT_S)
            self._segment(t, twin.time, twin.time + said_s, "patient", sentence)
            self._run_until(twin.time + said_s)
        line_s = speech_s(line)
        self._segment(t, twin.time, twin.time + line_s, "robot", line)
        twin.schedule(bh.Speak(twin.time, line_s))
        twin.run(line_s)
        self._deescalation = None
        return line_s


class Controller(NamedTuple):
    """What drives a session: the policy, its uncertainty (for the turn manager's backchannels),
    the observation layout it reads and the turn manager it was trained behind (None: none)."""

    act: Callable
    uncertainty: Callable | None
    observation: str
    manager: object | None
    name: str = "policy"

    def session(self, **kwargs) -> Session:
        return Session(self.act, observation=self.observation, uncertainty=self.uncertainty,
                       turn_manager=self.manager, policy_name=self.name, **kwargs)


BUILT_IN_POLICIES = ("reference", "rule")


def checkpoint_paths(specs) -> list[str]:
    """The specs among ``specs`` (``policy_from``'s) that name checkpoint files, not built-in policies."""
    return [spec for spec in specs or [] if spec not in BUILT_IN_POLICIES]


def policy_from(spec: str, observation: str = "vector") -> Controller:
    """``"reference"``, ``"rule"`` or a learner checkpoint -> its ``Controller``. A learner acts
    behind the turn manager, as in training (``ua`` of the run's config.json beside the
    checkpoint; on when there is none); the reference and rule policies act alone."""
    from control.interview.reference import reference_action
    from dialogue.turns import RULE_ACTION

    if spec == "reference":
        return Controller(reference_action, None, observation, None, "the reference policy")
    if spec == "rule":
        rule = RULE_ACTION.to_array()
        return Controller(lambda obs: rule, None, observation, None, "the rule policy")
    import json
    from pathlib import Path

    from control.learners.common import load_learner
    from control.learners.turn_manager import TurnManager

    learner = load_learner(spec)
    kind = getattr(learner, "observation", None) or getattr(learner.config, "observation", "vector")
    kind = kind if kind in ("vector", "dict") else "vector"
    try:
        ua = bool(json.loads((Path(spec).parent / "config.json").read_text())["run"].get("ua", True))
    except (OSError, ValueError, KeyError, TypeError):
        ua = True
    return Controller(lambda obs: learner.act(obs, explore=False), learner.uncertainty, kind, TurnManager(enabled=ua),
                      f"the learner {spec}")


def transcript_markdown(session: Session) -> str:
    """The closed-loop interview as read: robot and patient lines per item, each nod in place
    (a late one marked), from the session's timeline (run it with ``words=True``)."""
    lines = [f"# Closed-loop interview: patient {session.cohort.patients[int(session.core.patient[0])].id}", ""]
    answer: list[str] = []

    def flush():
        if answer:
            lines.append("**Patient:** " + " ".join(answer))
            lines.append("")
            answer.clear()

    for item, (_, key) in enumerate(session.item_starts):
        lines += [f"## {key}", ""]
        segments = sorted((seg for seg, i in zip(session.timeline, session.timeline_items) if i == item),
                          key=lambda seg: seg[0])
        for start, _, kind, text in segments:
            if kind == "robot":
                flush()
                lines += [f"**Robot** ({start:.1f} s): {text}", ""]
            elif kind == "patient":
                answer.append(text)
            elif kind.startswith("backchannel"):
                answer.append("[nod]" if kind == "backchannel" else "[late nod]")
        flush()
    for event in session.protocol.safety_events:
        lines.append(f"> Safety: {describe_event(event)}. Robot: \"{event['response']}\"")
    return "\n".join(lines)


def run_session_to_dir(policy: str, out, seed: int = 0, patient_id: str | None = None, log_csv=None) -> dict:
    """One closed-loop interview with ``policy`` written into ``out`` (see ``write_session``);
    ``log_csv``: also the twin's sysid log there (``twin.transfer`` CSV, every actuator's setpoint and
    angle at every control tick), refused if the file exists. An unstable twin is an error."""
    from pathlib import Path

    from twin.run import write_joint_log
    from twin.transfer import LoggingTwin, captured_mujoco_warnings, check_stable

    twin = None
    if log_csv is not None:
        if Path(log_csv).exists():
            raise ValueError(f"{log_csv} exists: a finished log is never overwritten; pick another --log-csv")
        twin = LoggingTwin.create(seed=seed, log_hz=None)  # the twin a session makes by default, logging
    session = policy_from(policy).session(seed=seed, patient_id=patient_id, words=True, twin=twin)
    with captured_mujoco_warnings():
        result = session.run()
    check_stable(session.twin.data, "the closed-loop session")
    written = write_session(session, result, policy, out)
    if log_csv is not None:
        write_joint_log(session.twin, log_csv)
    return written


def write_session(session: Session, result: dict, policy: str, out) -> dict:
    """``Session.run``'s result into ``out``: ``result.json`` (per-item actions and metrics, every
    backchannel with its command, landing and resume times, the screening outcome, timing),
    ``audit.jsonl`` (every protocol decision with its reason), ``transcript.md`` and the twin's wear
    report (``wear.json``, ``wear.md``, ``wear.png``)."""
    import json
    from pathlib import Path

    from twin.atomic import atomic_write_text
    from twin.wear import write_report

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    result = dict(result)
    wear = result.pop("wear")
    write_report(wear, out)
    result["policy"] = str(policy)
    common = ("items", "screening", "safety_events", "ended_early", "items_asked", "patient_id", "policy")
    record = result_record("closed_loop", result["patient_id"], session.seed, str(policy), result["items"],
                           result["screening"], result["safety_events"], result["ended_early"], result["simulated_s"],
                           {k: v for k, v in result.items() if k not in common})
    atomic_write_text(out / "result.json", json.dumps(record, indent=2, default=float))
    atomic_write_text(out / "audit.jsonl", "".join(json.dumps(e) + "\n" for e in session.protocol.audit))
    if session.words:
        atomic_write_text(out / "transcript.md", transcript_markdown(session) + "\n")
    return {**result, "wear_total": wear["total"]}


def run_text_interview_to_dir(patient_id: str, out, seed: int = 0, cohort_seed: int = 0) -> dict:
    """The text interview (``dialogue.interview``, rule timing, probes by value of information) of
    ``patient_id`` into ``out``: ``transcript.md``, ``result.json`` and ``audit.jsonl``. Returns the
    result with ``patient`` and ``true_totals``."""
    import json
    from pathlib import Path

    from dialogue.cohort import generate_cohort
    from dialogue.interview import Interview
    from twin.atomic import atomic_write_text

    patient = generate_cohort(seed=cohort_seed).get(patient_id)
    interview = Interview.from_seed(patient, seed)
    raw = interview.run()
    result = result_record("text", patient.id, seed, None, raw["items"], raw["screening"], raw["safety_events"],
                           raw["ended_early"], raw["duration_s"],
                           {k: raw[k] for k in ("probes", "clarifications", "items_covered")})
    out = Path(out)
    atomic_write_text(out / "transcript.md", interview.transcript_markdown(patient.id))
    atomic_write_text(out / "result.json", json.dumps(result, indent=2) + "\n")
    atomic_write_text(out / "audit.jsonl", "".join(json.dumps(e) + "\n" for e in interview.audit))
    return {**result, "true_totals": {"phq8": patient.phq8_total, "pclc": patient.pclc_total}}
