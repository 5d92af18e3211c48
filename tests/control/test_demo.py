"""The demo's video: a window of the closed-loop interview around its backchannel nods, and wear
gauges that show the budget used so far (not an hour extrapolated from the first seconds)."""

from __future__ import annotations

import numpy as np
import pytest

from control.closed_loop.video import WEAR_GAUGES, PolicyDriver, nod_window
from control.experiments.demo import VIDEO_S, describe_window, render_demo_video


@pytest.fixture(scope="module")
def driver():
    # The demo's patient and seed; the reference policy stands in for the demo's CEM policy.
    return PolicyDriver("reference", "S012", seed=0, items=None)


def _nods(segments, start, end):
    return [(s.start_s, s.kind) for s in segments if s.kind.startswith("backchannel") and start <= s.start_s < end]


def test_nod_window_prefers_a_late_nod_then_one_on_time_beside_it():
    timeline = [(10.0, 10.5, "backchannel", "nod"), (50.0, 50.5, "backchannel_late", "nod"),
                (55.0, 55.5, "backchannel", "nod"), (200.0, 200.5, "backchannel_late", "nod")]
    assert nod_window(timeline, 20.0, 300.0) == (46.0, 66.0)
    assert nod_window(timeline[:1], 20.0, 300.0) == (6.0, 26.0)  # opens 4 s before the nod
    assert nod_window(timeline[3:], 20.0, 210.0) == (190.0, 210.0)  # not past the interview's end
    assert nod_window([(0.0, 5.0, "robot", "Hello.")], 20.0, 300.0) == (0.0, 20.0)  # nothing nodded
    start, end = nod_window(timeline[1:2], 3.0, 300.0)  # a short window still shows its nod
    assert end - start == 3.0 and start <= 50.0 and 50.0 + 1.0 <= end


def test_the_demos_window_shows_backchannel_nods_a_late_one_among_them(driver):
    late = [s.start_s for s in driver.segments if s.kind == "backchannel_late"]
    assert late, "the demo's interview has a late nod (the test would pass vacuously without one)"
    start, end = nod_window(driver.segments, VIDEO_S, driver.duration_s)
    assert end - start == pytest.approx(VIDEO_S)
    shown = _nods(driver.segments, start, end)
    assert any(kind == "backchannel_late" for _, kind in shown)
    # The speech track of the window: every line heard in it, timed from its start.
    speech = driver.speech_segments(start, end)
    assert speech and all(-60.0 < at < end - start for at, *_ in speech)


def test_wear_gauges_show_the_budget_used_so_far(driver):
    trace = driver.session.wear_trace
    for when, shares in trace[1:]:  # exact where the session measured it
        used = driver.budget_hours_at(when)
        for name in WEAR_GAUGES:
            assert used[name] == pytest.approx(shares[name] * when / 3600.0, rel=1e-9)
    grid = np.linspace(0.0, driver.twin.time, 200)
    series = np.array([[driver.budget_hours_at(t)[name] for name in WEAR_GAUGES] for t in grid])
    assert np.all(np.diff(series, axis=0) >= -1e-15)  # never runs backwards
    final = driver.twin.wear.summary()["actuators"]
    for name in WEAR_GAUGES:  # the ledger's own budget-hours at the interview's end
        assert driver.budget_hours_at(driver.twin.time)[name] == pytest.approx(final[name]["budget_hours_used"])
    # A video of the first 20 s: early frames show a small share of the 20 s budget, not an hour's rate.
    early = driver.budget_hours_at(2.9)
    assert all(early[name] / (20.0 / 3600.0) < 0.5 for name in WEAR_GAUGES)


def test_the_demo_renders_its_window_around_the_nods(tmp_path, gl):
    import imageio.v3 as iio

    rendered = render_demo_video("S012", tmp_path / "demo.mp4", "reference", seconds=3.0, fps=2.0, size=(320, 180),
                                 notice=lambda line: None)
    assert rendered["frames"] == 6 and rendered["end_s"] - rendered["start_s"] == pytest.approx(3.0)
    assert rendered["nods"] and all(rendered["start_s"] <= n["t_s"] < rendered["end_s"] for n in rendered["nods"])
    assert any(n["late"] for n in rendered["nods"]) and "(late: red)" in describe_window(rendered)
    frames = iio.imread(tmp_path / "demo.mp4")
    assert frames.shape == (6, 180, 320, 3) and frames.std() > 10


def test_the_demo_refuses_a_folder_that_is_not_a_demo(tmp_path, capsys):
    from control.cli import main

    (tmp_path / "policy").mkdir()
    (tmp_path / "policy" / "final.pt").write_bytes(b"a user's run")
    (tmp_path / "study.json").write_text("{}")
    assert main(["demo", "--out", str(tmp_path)]) == 2
    assert "holds more than a demo (study.json)" in capsys.readouterr().err
    assert (tmp_path / "policy" / "final.pt").read_bytes() == b"a user's run"


def test_the_demo_never_deletes_a_policy_run_that_is_not_its_own(tmp_path, capsys):
    from control.cli import main

    assert main(["train", "--algo", "cem", "--episodes", "64", "--out", str(tmp_path / "policy")]) == 0
    before = (tmp_path / "policy" / "final.pt").read_bytes()
    assert main(["demo", "--out", str(tmp_path)]) == 2
    assert "not this demo's CEM run" in capsys.readouterr().err
    assert (tmp_path / "policy" / "final.pt").read_bytes() == before
