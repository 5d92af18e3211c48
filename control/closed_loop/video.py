"""Rollout videos of an interview: the dialogue drives the physical twin and the rendered patient.

Two drivers feed the renderer, which only sees a driver's ``robot_angles(t)``,
``patient_state(t)``, ``info_at(t)`` and ``budget_hours_at(t)``:

* ``PolicyDriver`` (``render --policy``): the closed-loop session (``control.closed_loop.session``). A
  policy (a learner checkpoint, ``reference`` or ``rule``) times every turn, the twin executes
  it at its control rate, and the video replays the twin's logged joint angles; the patient's
  words are the answer bank's answers composed again, a nod that landed after the patient
  resumed is marked red on the timeline.
* ``ScriptedDriver`` (no policy): the text interview runs first under a fixed timing rule and
  yields a timeline (robot utterances, speech units, backchannels, rapport); the twin then
  executes gaze, nods and speech mouth motion on it.

In both, the patient's face, head and eyes follow the patient agent's nonverbal streams.
"""

from __future__ import annotations

import math
import os
import tempfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dialogue.cohort import generate_cohort
from dialogue.instruments import PCLC, PHQ8
from dialogue.interview import Interview, InterviewConfig
from dialogue.patient import PatientAgent
from twin import behaviours as bh
from twin.runtime import Twin

# Where the patient's eyes are in the interview scene (models/patient places them there).
PATIENT_EYES = (1.1, 0.0, 1.17)
# Main view first (the two-shot), then the insets: the robot's face and the patient's face.
VIEWS = ("wide", "over_patient", "over_robot")
WEAR_GAUGES = ("neck_upper_pitch", "eye_left_yaw", "lid_upper_left", "jaw_pitch")
# A window around the session's nods (``nod_window``): it opens this long before its first nod,
# so the patient's words that drew it are on screen, and shows a nod only with a second after it
# (the apex lands about 0.3 s after the command).
NOD_LEAD_S, NOD_SHOWN_S = 4.0, 1.0
BACKCHANNELS = ("backchannel", "backchannel_late")


@dataclass
class Segment:
    start_s: float
    end_s: float
    kind: str  # robot | patient | backchannel
    text: str


def clock(t: float) -> str:
    return f"{int(t // 60):02d}:{int(t % 60):02d}"


def nod_window(segments, length_s: float, end_s: float, lead_s: float = NOD_LEAD_S) -> tuple[float, float]:
    """The ``length_s`` window of a session's timeline (``Segment``s, or (start, end, kind, text)) to
    show its backchannels: one with a late nod where the session has one, then one with an on-time
    nod beside it, then the most nods, then the earliest. (0, length_s) where nothing nodded."""
    nods = sorted((float(seg[0]), seg[2] == "backchannel_late") for seg in map(_fields, segments)
                  if seg[2] in BACKCHANNELS)
    after = min(NOD_SHOWN_S, 0.5 * length_s)  # a short window still shows its nod
    lead_s = min(lead_s, length_s - after)
    best = None
    for when, _ in nods:
        start = max(0.0, min(when - lead_s, end_s - length_s))
        stop = min(start + length_s, end_s)
        shown = [late for at, late in nods if start <= at and at + after <= stop]
        key = (any(shown), any(shown) and not all(shown), len(shown), -start)
        if best is None or key > best[0]:
            best = (key, start, stop)
    return (best[1], best[2]) if best else (0.0, min(length_s, end_s))


def _fields(seg) -> tuple:
    return (seg.start_s, seg.end_s, seg.kind, seg.text) if isinstance(seg, Segment) else tuple(seg)


def _latest(trace, t: float, default):
    """The value of the last (time, value) entry of ``trace`` at or before ``t``, else ``default``."""
    value = default
    for when, v in trace:
        if when <= t:
            value = v
    return value


class _Driver:
    """What both drivers share: the patient's streams, the overlays, the voices. A subclass sets
    ``patient``, ``agent``, ``segments``, ``item_starts`` [(t, "phq8:1")], ``rapport_trace``
    [(t, rapport)], ``duration_s``, ``result`` and ``twin``, and answers ``robot_angles``,
    ``timing_at`` and ``budget_hours_at``."""

    def _patient_streams(self, fps: float) -> dict[str, np.ndarray]:
        """The patient's nonverbal streams over the whole video, speaking where the timeline says."""
        speaking = np.zeros(int(math.ceil(self.duration_s * fps)), dtype=bool)
        for seg in self.segments:
            if seg.kind == "patient":
                speaking[int(seg.start_s * fps):int(math.ceil(seg.end_s * fps))] = True
        parts: list[dict[str, np.ndarray]] = []
        start = 0
        while start < len(speaking):
            end = start
            while end < len(speaking) and speaking[end] == speaking[start]:
                end += 1
            parts.append(self.agent.nonverbal((end - start) / fps, bool(speaking[start]), fps=fps))
            start = end
        keys = set.intersection(*(set(p) for p in parts))
        streams = {k: np.concatenate([p[k] for p in parts]) for k in keys if k != "t"}
        streams["t"] = np.arange(len(next(iter(streams.values())))) / fps
        self._fps = fps
        return streams

    def patient_state(self, t: float) -> dict[str, float]:
        i = min(int(t * self._fps), len(self._streams["t"]) - 1)
        return {k: float(v[i]) for k, v in self._streams.items() if k != "t"}

    def info_at(self, t: float) -> dict:
        """What the overlays show at time ``t``."""
        item_label = _latest(self.item_starts, t, "")
        item_text = ""
        if item_label:
            instrument, number = item_label.split(":")
            inst = PHQ8 if instrument == "phq8" else PCLC
            item = inst.items[int(number) - 1]
            item_text = f"{'PHQ-8' if instrument == 'phq8' else 'PCL-C'} {number}/{len(inst.items)}: {item.text}"
        speaker, subtitle = "", ""
        for seg in self.segments:
            if seg.kind in ("robot", "patient") and seg.start_s <= t <= seg.end_s + 0.4:
                speaker, subtitle = seg.kind, seg.text
        if speaker == "patient":  # the answer so far, not only its latest speech unit
            answer: list[str] = []
            for seg in self.segments:
                if seg.start_s > t:
                    break
                if seg.kind == "robot":
                    answer = []
                elif seg.kind == "patient":
                    answer.append(seg.text)
            subtitle = " ".join(answer[-4:])
        rapport = _latest(self.rapport_trace, t, self.rapport_trace[0][1])
        timeline = [(s.start_s, s.end_s, s.kind) for s in self.segments if s.end_s >= t - 8.0 and s.start_s <= t + 2.0]
        return {"item": item_text, "speaker": speaker, "subtitle": subtitle, "rapport": rapport,
                "timeline": timeline, "timing": self.timing_at(t)}

    def speech_segments(self, start_s: float = 0.0, end_s: float = math.inf) -> list[tuple[float, str, str, dict]]:
        """The speech heard between ``start_s`` and ``end_s``, timed from ``start_s`` (a line begun
        earlier starts before 0: its head is cut)."""
        voices = {"robot": {"rate_wpm": 150, "pitch": 40}, "patient": patient_voice(self.patient.profile)}
        merged: list[tuple[float, str, str, dict]] = []
        for seg in self.segments:
            if seg.kind in voices and seg.end_s > start_s and seg.start_s < end_s:
                voice = dict(voices[seg.kind])
                if seg.kind == "robot" and seg.end_s > seg.start_s:  # a line longer than its slot is voiced faster
                    voice["rate_wpm"] = max(voice["rate_wpm"], int(np.ceil(60 * len(seg.text.split())
                                                                           / (seg.end_s - seg.start_s))))
                merged.append((seg.start_s - start_s, seg.kind, seg.text, voice))
        return merged


def patient_voice(profile) -> dict:
    """espeak-ng settings for a patient's voice from its profile: words per minute from the
    speech rate (about 1.4 syllables a word, an assumption) and the pitch setting from the
    patient's mean F0."""
    return {"rate_wpm": int(60 * profile.speech_rate_sps / 1.4),
            "pitch": int(np.clip(20 + (profile.pitch_hz - 100) / 2, 10, 90))}


class ScriptedDriver(_Driver):
    """Runs the text interview, then replays it on the twin and the patient, frame by frame."""

    def __init__(self, patient_id: str, seed: int = 0, items: int | None = 2, cohort_seed: int = 0) -> None:
        cohort = generate_cohort(seed=cohort_seed)
        self.patient = cohort.get(patient_id)
        self.interview = Interview.from_seed(self.patient, seed, InterviewConfig(max_items=items))
        self.agent = self.interview.agent
        self.result = self.interview.run()
        self.segments = sorted((Segment(float(a), float(b), kind, text) for a, b, kind, text in self.interview.timeline),
                               key=lambda seg: seg.start_s)
        self.item_starts, self.rapport_trace = self.interview.item_starts, self.interview.rapport_trace
        self.duration_s = float(self.result["duration_s"]) + 1.0
        self.action = self.interview.action
        self.twin = Twin.create(seed=seed, log_hz=None)
        self._schedule_robot()
        self._streams = self._patient_streams(fps=30.0)

    def _schedule_robot(self) -> None:
        twin = self.twin
        twin.schedule(bh.GazeAt(0.0, PATIENT_EYES))
        twin.schedule(bh.Idle(0.0, True))
        for seg in self.segments:
            if seg.kind == "robot":
                twin.schedule(bh.Speak(seg.start_s, max(0.2, seg.end_s - seg.start_s)))
            elif seg.kind == "backchannel":
                kinds = ("nod",) if self.action.immediacy_gain < 1.05 else ("nod", "smile")
                twin.schedule(bh.Backchannel(seg.start_s, kinds, min(1.2, self.action.immediacy_gain)))

    def robot_angles(self, t: float) -> np.ndarray:
        """Steps the twin up to ``t`` (frames come in time order)."""
        ticks = int(round(t / self.twin.dt_tick)) - self.twin.tick
        for _ in range(max(0, ticks)):
            self.twin.step()
        return self.twin.joint_angles()

    def timing_at(self, t: float) -> tuple:
        return tuple(self.action.to_array().tolist())

    def budget_hours_at(self, t: float) -> dict[str, float]:
        """Per actuator, the hours of interviewing its service plan allows for its wear up to ``t``
        (``twin.wear``'s budget_hours_used; the twin has run to ``t``)."""
        return {name: a["budget_hours_used"] for name, a in self.twin.wear.summary()["actuators"].items()}


class PolicyDriver(_Driver):
    """One closed-loop session (``control.closed_loop.session``) with ``policy``, replayed frame by frame.

    The whole 25-item interview runs first (its result and the twin's wear are the interview's);
    the video shows the first ``items`` items. The twin logs its joint angles at ``log_hz``,
    interpolated linearly between samples for each frame."""

    def __init__(self, policy: str, patient_id: str, seed: int = 0, items: int | None = 2,
                 log_hz: float = 50.0) -> None:
        from control.closed_loop.session import policy_from

        self.twin = Twin.create(seed=seed, log_hz=log_hz)
        session = policy_from(policy).session(seed=seed, patient_id=patient_id, twin=self.twin, words=True)
        self.session = session
        self.result = session.run()
        self.patient = session.cohort.get(patient_id)
        self.agent = PatientAgent(self.patient, np.random.default_rng(seed))
        self.segments = sorted((Segment(*seg) for seg in session.timeline), key=lambda seg: seg.start_s)
        self.item_starts, self.rapport_trace = session.item_starts, session.rapport_trace
        shown = len(session.item_starts) if items is None else min(int(items), len(session.item_starts))
        end = session.item_starts[shown][0] if shown < len(session.item_starts) else self.twin.time
        self.duration_s = min(end + 1.0, self.twin.time)
        log = self.twin.log()
        self._log_t, self._log_q = log["t"], log["q"]
        self._actions = [(start, tuple(step["action"])) for (start, _), step in zip(session.item_starts, session.steps)]
        self._streams = self._patient_streams(fps=30.0)

    def robot_angles(self, t: float) -> np.ndarray:
        ts, q = self._log_t, self._log_q
        i = int(np.clip(np.searchsorted(ts, t), 1, len(ts) - 1))
        f = float(np.clip((t - ts[i - 1]) / (ts[i] - ts[i - 1]), 0.0, 1.0))
        return (1.0 - f) * q[i - 1] + f * q[i]

    def timing_at(self, t: float) -> tuple:
        return _latest(self._actions, t, self._actions[0][1])

    def budget_hours_at(self, t: float) -> dict[str, float]:
        """As ``ScriptedDriver.budget_hours_at``, from the session's wear trace (taken after each
        item): worst share x elapsed hours is exact there, and interpolated linearly between."""
        trace = self.session.wear_trace
        names = list(trace[0][1])
        times = np.array([when for when, _ in trace])
        used = np.array([[shares[name] * when / 3600.0 for name in names] for when, shares in trace])
        return {name: float(np.interp(t, times, used[:, k])) for k, name in enumerate(names)}


def render_interview(patient_id: str, out: str | os.PathLike[str], *, seconds: float | None = None,
                     size: tuple[int, int] = (960, 540), fps: float = 30.0, seed: int = 0, items: int | None = 2,
                     appearance: str | None = None, audio: bool = True,
                     progress: Callable[[float, float], None] | None = None,
                     notice: Callable[[str], None] = print, policy: str | None = None,
                     start_s: float = 0.0, around_nods: bool = False) -> dict:
    """Render an interview of ``patient_id`` to ``out`` (.mp4, or .gif): scripted, or closed-loop
    under ``policy`` (a checkpoint, ``reference`` or ``rule``; see ``PolicyDriver``). The video
    covers ``seconds`` (default: to the end of the first ``items`` items) from ``start_s``; with
    ``around_nods`` it covers the window of ``seconds`` (default 20) of the whole interview that
    ``nod_window`` picks around its backchannels. The wear gauges show each actuator's budget used
    so far, as a share of what its service plan allows up to the video's last frame."""
    from twin import face as face_module
    from twin.render import FrameInfo, compose_frame, view_slots
    from twin.scene import InterviewScene
    from twin.video import VideoWriter, synthesize_speech

    if not (fps > 0 and math.isfinite(fps)):
        raise ValueError(f"--fps must be a positive number, got {fps!r}")
    if not str(out).endswith((".mp4", ".gif")):
        raise ValueError(f"--out must end in .mp4 or .gif, got {str(out)!r}")
    if appearance is not None and appearance not in face_module.APPEARANCES:
        raise ValueError(f"unknown appearance {appearance!r}; choose from {sorted(face_module.APPEARANCES)}")
    if items is not None and int(items) < 1:
        raise ValueError(f"--items must be >= 1, got {items!r}")
    if not (math.isfinite(start_s) and start_s >= 0):
        raise ValueError(f"--start must be a finite number >= 0, got {start_s!r}")
    if seconds is not None and not float(seconds) > 0:
        raise ValueError(f"--seconds must be positive, got {seconds!r}")
    driver = (ScriptedDriver(patient_id, seed=seed, items=items) if policy is None
              else PolicyDriver(policy, patient_id, seed=seed, items=None if around_nods else items))
    if around_nods:
        start_s, end_s = nod_window(driver.segments, 20.0 if seconds is None else float(seconds), driver.duration_s)
    else:
        end_s = driver.duration_s if seconds is None else min(start_s + float(seconds), driver.duration_s)
    duration = end_s - start_s
    if not duration > 0:
        raise ValueError(f"--start {start_s:g} is past the interview's end ({driver.duration_s:.1f} s)")
    scene = InterviewScene()
    face = face_module.PatientFace(scene.model)
    # A stable per-patient default look (str hash is salted per process, crc32 is not).
    key = appearance or sorted(face_module.APPEARANCES)[zlib.crc32(patient_id.encode()) % len(face_module.APPEARANCES)]
    if key not in face_module.APPEARANCES:
        raise ValueError(f"unknown appearance {key!r}; choose from {sorted(face_module.APPEARANCES)}")
    face_module.apply_appearance(scene.model, face_module.APPEARANCES[key])
    face.set_shape(face_module.APPEARANCES[key].shape)
    scene.before_render.append(face.upload)

    audio_path = None
    if audio and str(out).endswith(".mp4"):
        handle, name = tempfile.mkstemp(suffix=".wav")
        os.close(handle)
        if synthesize_speech(driver.speech_segments(start_s, end_s), duration, Path(name)):
            audio_path = Path(name)
        else:
            Path(name).unlink(missing_ok=True)
            notice("espeak-ng is not installed: the video is silent, with subtitles")
    n_frames = int(round(duration * fps))
    slots = view_slots(size, len(VIEWS))
    try:
        with VideoWriter(out, fps=fps, size=size, audio=audio_path) as writer:
            for k in range(n_frames):
                t = start_s + k / fps
                state = driver.patient_state(t)
                scene.set_robot(driver.twin.names, driver.robot_angles(t))
                face.set_weights(face_module.weights_from_aus({a: state[a] for a in face_module.AU_TO_BLENDSHAPES
                                                               if a in state}))
                face.set_pose(scene.data, head_yaw=state.get("head_yaw", 0.0),
                              head_pitch=state.get("head_pitch", 0.0), head_roll=state.get("head_roll", 0.0),
                              gaze_yaw=state.get("gaze_yaw", 0.0), gaze_pitch=state.get("gaze_pitch", 0.0),
                              posture=state.get("posture", 0.0))
                scene.forward()
                views = {camera: scene.render(camera, w, h) for camera, (_, _, w, h) in zip(VIEWS, slots)}
                if k % max(1, int(fps)) == 0:  # the ledger summary is not free: once a second
                    used = driver.budget_hours_at(t)
                    # Budget used so far over what the plan allows to the last frame: it fills as the
                    # video runs and ends at the interview's hourly budget share up to there.
                    gauges = {name: used[name] / (end_s / 3600.0) for name in WEAR_GAUGES}
                info = driver.info_at(t)
                frame = compose_frame(views, FrameInfo(t_s=t, title=f"patient {patient_id}", wear=gauges,
                                                       wear_title=f"WEAR (budget to {clock(end_s)})", **info),
                                      size=size)
                writer.write(frame)
                if progress and (k % 10 == 0 or k == n_frames - 1):
                    progress(k + 1, n_frames)
    finally:
        if audio_path:
            audio_path.unlink(missing_ok=True)
    nods = [{"t_s": seg.start_s, "late": seg.kind == "backchannel_late"} for seg in driver.segments
            if seg.kind in BACKCHANNELS and start_s <= seg.start_s < end_s]
    return {"frames": n_frames, "fps": fps, "duration_s": n_frames / fps, "start_s": start_s,
            "end_s": start_s + n_frames / fps, "nods": nods, "audio": audio_path is not None,
            "appearance": key, "interview": driver.result, "driver": driver}


def write_rendered_session(rendered: dict, policy: str, out) -> dict:
    """A policy-driven video's closed-loop session (``render_interview(..., policy=...)``'s result)
    into ``out``: ``result.json``, ``audit.jsonl``, ``transcript.md`` and the wear report."""
    from control.closed_loop.session import write_session

    driver = rendered["driver"]
    return write_session(driver.session, driver.result, policy, out)
