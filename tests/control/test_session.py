"""The closed-loop session: the twin plays every turn; with nominal dynamics it agrees with the
event-level environment, and a slowed actuator's late backchannels count as mistimed."""

from __future__ import annotations

import numpy as np
import pytest

from control.closed_loop.session import Session, slowed_specs
from control.interview.env import AmecaInterviewEnv
from twin.runtime import Twin

RULE = np.array([12.0, 3.5, 0.6, 0.4, 1.0])
CHATTY = np.array([12.0, 3.5, 0.85, 0.4, 1.0])  # many backchannels


def env_episode(seed: int, action: np.ndarray) -> tuple[float, np.ndarray]:
    env = AmecaInterviewEnv()
    env.reset(seed=seed)
    total, metrics = 0.0, []
    for _ in range(25):
        _, reward, _, _, info = env.step(action)
        total += reward
        metrics.append(info["metrics"])
    return total, np.array(metrics)


@pytest.mark.parametrize("seed", [0, 1])
def test_session_agrees_with_the_environment_under_nominal_dynamics(seed):
    """Tolerance: the episode return within 3 %, every continuous metric's episode mean within
    0.05 and the per-item yes/no metrics (coverage, clarity, cut consistency) within 2 of the 25
    items.
    The event level assumes a backchannel lands 0.27 s after its onset; the nominal twin's nod
    peaks after 0.26-0.28 s, so pauses in that window can count differently and rapport drifts a
    little."""
    result = Session(lambda obs: RULE, seed=seed).run()
    env_return, env_metrics = env_episode(seed, RULE)
    session_metrics = np.array([s["metrics"] for s in result["steps"]])
    assert abs(result["return"] - env_return) <= 0.03 * env_return
    gap = np.abs(session_metrics.mean(0) - env_metrics.mean(0))
    discrete = [0, 7, 8]
    assert np.all(np.delete(gap, discrete) <= 0.05), gap
    assert np.all(gap[discrete] <= 2 / 25 + 1e-9), gap
    assert result["backchannels"] and all(0.2 < b["landed_s"] - b["command_s"] < 0.32 for b in result["backchannels"])
    assert result["simulated_s"] > 200 and result["wear"]


def test_a_backchannel_landing_after_the_patient_resumes_is_mistimed():
    nominal = Session(lambda obs: CHATTY, seed=4).run()
    model, specs = slowed_specs(5.0)  # the neck pitch servo at a fifth of its speed limits
    slow = Session(lambda obs: CHATTY, seed=4, twin=Twin(model, specs, rng=np.random.default_rng(4),
                                                         log_hz=None)).run()
    late = [b for b in slow["backchannels"] if b["landed_s"] > b["resume_s"]]
    assert late and all(not b["lands"] for b in late)
    assert slow["late_by_twin"] >= 1  # the rule would have counted these as well timed
    assert min(b["landed_s"] - b["command_s"] for b in slow["backchannels"]) > 0.32
    assert slow["mistimed_backchannels"] > nominal["mistimed_backchannels"]
    precision = [np.mean([s["metrics"][9] for s in r["steps"]]) for r in (nominal, slow)]
    assert precision[1] < precision[0]


def test_interview_cli_with_a_policy_runs_the_closed_loop(tmp_path, capsys):
    import json

    from control.cli import main

    assert main(["interview", "--patient", "S012", "--policy", "reference", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["patient"] == "S012" and len(result["steps"]) == 25 and result["policy"] == "reference"
    assert result["format"] == "ameca-sim/interview-result/1" and result["mode"] == "closed_loop"
    assert (tmp_path / "wear.md").exists() and "closed-loop return" in capsys.readouterr().out
    assert main(["interview", "--patient", "S012", "--policy", str(tmp_path / "none.pt"), "--out", str(tmp_path)]) == 2
    transcript = (tmp_path / "transcript.md").read_text()
    assert transcript.count("**Robot**") >= 25 and "**Patient:**" in transcript


def test_session_timeline_is_what_the_twin_and_the_patient_did():
    from control.closed_loop.session import transcript_markdown
    from control.interview.batched import OVERLAP_YIELD_S
    from control.interview.env import ITEMS

    interrupting = np.array([10.0, 3.0, 0.85, 0.7, 1.0])  # short waits, high tolerance: cut-offs
    session = Session(lambda obs: interrupting, seed=0, words=True)
    result = session.run()
    assert [key for _, key in session.item_starts] == [f"{i.instrument}:{i.number}" for i in ITEMS]
    assert len(session.timeline_items) == len(session.timeline)
    patient = sorted((s for s in session.timeline if s[2] in ("patient", "pause")), key=lambda s: s[0])
    assert all(a[1] <= b[0] + 1e-9 for a, b in zip(patient, patient[1:]))  # one voice, never overlapping itself
    assert all(s[3] for s in patient if s[2] == "patient")  # every unit has its words
    # Every nod segment is a commanded backchannel; red exactly when the twin landed it late.
    nods = sorted((s for s in session.timeline if s[2].startswith("backchannel")), key=lambda s: s[0])
    commanded = sorted(result["backchannels"], key=lambda b: b["command_s"])
    assert [round(s[0], 3) for s in nods] == [b["command_s"] for b in commanded]
    assert all((s[2] == "backchannel_late") == (b["landed_s"] > b["resume_s"]) for s, b in zip(nods, commanded))
    pauses = [s for s in patient if s[2] == "pause"]
    assert all(any(p[0] < n[0] < p[1] for p in pauses) for n in nods)  # placed in a pause of the speech
    # A cut-off answer: the patient resumes after the pause the robot took the turn in and talks
    # over the robot's next words for at most the yield time.
    robot = np.array(sorted(s[0] for s in session.timeline if s[2] == "robot"))
    spoken = sorted((s for s in session.timeline if s[2] == "patient"), key=lambda s: s[0])
    cut = [k for k, s in enumerate(spoken) if s[3].endswith(" -")]
    assert len(cut) >= 5
    tick = session.twin.dt_tick  # the twin starts the robot's words on its control tick
    over = 0
    for k in cut:
        start, end = spoken[k][:2]
        r_next = robot[robot > spoken[k - 1][1]].min()  # the robot's words after the unit before the cut
        assert end <= max(start, r_next) + OVERLAP_YIELD_S + tick
        over += end > r_next - tick  # else the resumed unit ended before the robot's latency ran out
    assert over >= len(cut) / 2
    # The transcript keeps each fragment under the item it answered.
    transcript = transcript_markdown(session)
    for (_, _, kind, text), item in zip(session.timeline, session.timeline_items):
        if kind == "patient" and text.endswith(" -"):
            section = transcript.split(f"## {session.item_starts[item][1]}\n", 1)[1].split("\n## ", 1)[0]
            assert text in section
    starts = np.array([t for t, _ in session.item_starts])
    assert np.all(np.diff(starts) > 0) and starts[-1] < result["simulated_s"]
    rapport = [r for _, r in session.rapport_trace]
    assert len(rapport) == 26 and rapport[-1] == pytest.approx(float(session.core.rapport[0]))


def test_answer_bank_words_are_the_answers_the_bank_stores():
    from control.interview import answer_bank
    from dialogue.patient import count_syllables

    bank = answer_bank.load()
    rng = np.random.default_rng(0)
    cells = [c for c in range(answer_bank.N_CELLS) if bank["most"][c, 0] > 0]
    for cell in rng.choice(cells, 12, replace=False):
        i, k, r, h, s = answer_bank.decode_cell(int(cell))
        assert answer_bank.cell_index(i, k, r, h, s) == cell
        entry = int(rng.integers(answer_bank.ENTRIES))
        n_units = int(rng.integers(bank["least"][cell, entry], bank["most"][cell, entry] + 1))
        units = answer_bank.unit_texts(int(cell), entry, n_units)
        assert len(units) == n_units
        assert [min(count_syllables(u), 255) for u in units] == bank["syllables"][cell, entry, n_units - 1,
                                                                                  :n_units].tolist()
    with pytest.raises(ValueError, match="units"):
        answer_bank.unit_texts(int(cells[0]), 0, 99)


def test_a_learner_drives_the_session_behind_the_turn_manager_it_was_trained_with(tmp_path):
    import json

    from control.closed_loop.session import policy_from
    from control.experiments.train import RunConfig, run
    from control.learners.turn_manager import TurnManager

    for ua in (True, False):
        run(RunConfig(algo="cem", episodes=64, eval_every=64, ua=ua), tmp_path / str(ua))
        controller = policy_from(str(tmp_path / str(ua) / "final.pt"))
        assert isinstance(controller.manager, TurnManager) and controller.manager.enabled is ua
        assert json.loads((tmp_path / str(ua) / "config.json").read_text())["run"]["ua"] is ua
    assert policy_from("reference").manager is None and policy_from("rule").manager is None
    # The manager is in the loop: what the twin executed differs from what the policy proposed
    # somewhere in the interview (minimum / maximum dwell, backchannel injection).
    controller = policy_from(str(tmp_path / "True" / "final.pt"))
    session = controller.session(seed=2)
    proposed = []
    act = session.policy
    session.policy = lambda obs: proposed.append(np.asarray(act(obs), float).reshape(5)) or proposed[-1]
    result = session.run()
    executed = np.array([s["action"] for s in result["steps"]])
    assert executed.shape == (25, 5) and not np.allclose(executed, np.array(proposed))
