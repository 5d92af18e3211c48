"""transfer: randomised heads against thresholds; every trial's full draw is recorded and one trial
reruns exactly from transfer.json; failures name criterion and actuator; bad range or threshold
files fail with one line (exit 2) and write nothing."""

from __future__ import annotations

import json

import numpy as np
import pytest

from control.cli import main
from control.closed_loop.transfer_test import MIN_TRIALS_FOR_PERCENTILES, markdown, summarise
from twin.transfer import PER_ACTUATOR, PER_HEAD, draw_head, load_ranges, randomised_twin, twin_from_draw


def strict_json(path):
    def refuse(constant):
        raise AssertionError(f"{path} holds {constant}")
    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One trial of the rule policy, with thresholds it must fail (tracking 0 deg, a service interval
    of a century) so that the failures are recorded."""
    root = tmp_path_factory.mktemp("transfer")
    ranges, thresholds = root / "ranges.json", root / "thresholds.json"
    ranges.write_text(json.dumps({"delay_s": [0.02, 0.02], "gain_scale": [0.9, 1.1], "backlash_rad": [0.003, 0.003]}))
    thresholds.write_text(json.dumps({"tracking_rms_deg": 0.0, "min_service_interval_h": 876000}))
    # The fast physics preset: the plumbing is the same and a trial costs a third.
    assert main(["transfer", "--policy", "rule", "--trials", "1", "--ranges", str(ranges), "--thresholds",
                 str(thresholds), "--physics", "fast", "--out", str(root / "out")]) == 0
    return root / "out"


def test_transfer_records_every_draw_and_names_failures(recorded):
    report = strict_json(recorded / "transfer.json")
    trial = report["trials_detail"][0]
    draw = trial["draw"]
    assert set(draw) == set(PER_ACTUATOR + PER_HEAD)
    assert draw["delay_s"] == 0.02 and set(draw["backlash_rad"].values()) == {0.003}
    assert trial["applied_delay_s"] == pytest.approx(0.02)  # two whole control ticks
    for key in PER_ACTUATOR:  # each actuator's own value
        assert len(draw[key]) == 32
    assert all(0.9 <= g <= 1.1 for g in draw["gain_scale"].values()) and np.ptp(list(draw["gain_scale"].values())) > 0
    assert set(trial["pass"]) == set(report["thresholds"]) and not trial["passed"]
    failed = {f["criterion"]: f for f in trial["failures"]}
    assert failed["tracking_rms_deg"]["actuator"] in draw["gain_scale"]
    assert failed["tracking_rms_deg"]["threshold"] == 0.0 and failed["tracking_rms_deg"]["value"] > 0
    assert failed["min_service_interval_h"]["actuator"] in draw["gain_scale"]
    assert report["ranges"]["backlash_rad"] == [0.003, 0.003] and report["model_digest"] and report["physics"] == "fast"
    summary = report["summary"]["tracking_rms_deg"]
    assert summary["mean"] > 0 and "p5" not in summary and "p95" not in summary  # 1 trial: no tails
    md = (recorded / "transfer.md").read_text()
    assert "pass rate" in md and "5 %" not in md.split("\n\n")[1] and "need at least 20 trials" in md
    assert "FAIL: tracking_rms_deg" in md and " at " in md


def test_a_recorded_trial_reruns_exactly(recorded, capsys):
    path = recorded / "transfer.json"
    before = path.read_bytes()
    assert main(["transfer", "--replay-trial", "0", "--from", str(path)]) == 0
    out = capsys.readouterr().out
    assert "same result as recorded" in out and "FAIL" in out
    assert path.read_bytes() == before  # a replay writes nothing


def test_a_replay_refuses_what_it_cannot_rerun_exactly(recorded, tmp_path, capsys):
    report = json.loads((recorded / "transfer.json").read_text())
    cases = [({**report, "model_digest": "0" * 64}, "the twin's model changed"),
             ({**report, "trials_detail": [{**report["trials_detail"][0], "draw": {"delay_s": 0.02}}]}, "draw must have"),
             ({**report, "trials_detail": [{**report["trials_detail"][0],
                                            "draw": {**report["trials_detail"][0]["draw"], "sensor_noise_rad": 10}}]},
              "sensor_noise_rad must be in"),
             ({**report, "seed": True}, "seed must be a whole number")]
    for i, (record, match) in enumerate(cases):
        path = tmp_path / f"t{i}.json"
        path.write_text(json.dumps(record))
        assert main(["transfer", "--replay-trial", "0", "--from", str(path)]) == 2
        err = capsys.readouterr().err
        assert match in err and str(path) in err and err.count("\n") == 1, match
    assert main(["transfer", "--replay-trial", "5", "--from", str(recorded / "transfer.json")]) == 2
    assert "holds trials [0]" in capsys.readouterr().err
    assert main(["transfer", "--replay-trial", "0", "--from", str(recorded / "transfer.json"), "--policy", "rule"]) == 2
    assert "drop --policy" in capsys.readouterr().err
    # A finished transfer test is never overwritten.
    assert main(["transfer", "--policy", "rule", "--trials", "1", "--out", str(recorded)]) == 2
    assert "never overwritten" in capsys.readouterr().err


def test_a_recorded_draw_rebuilds_the_same_head_and_only_it():
    twin, drawn, noise = randomised_twin(load_ranges(None), np.random.default_rng(3), seed=3)
    again = twin_from_draw(json.loads(json.dumps(drawn)), seed=3)  # through JSON, as transfer.json holds it
    for field in ("actuator_gainprm", "actuator_biasprm", "dof_damping", "dof_armature", "dof_frictionloss"):
        np.testing.assert_array_equal(getattr(twin.model, field), getattr(again.model, field))
    np.testing.assert_array_equal(twin.backlash, again.backlash)
    assert noise == drawn["sensor_noise_rad"]
    edited = json.loads(json.dumps(drawn))
    edited["damping_scale"]["jaw_pitch"] *= 1.1
    other = twin_from_draw(edited, seed=3)
    assert (other.model.dof_damping != twin.model.dof_damping).sum() == 1  # the draw, not the seed, makes the head


def test_percentiles_only_with_enough_trials():
    limits = {k: 1.0 for k in ("tracking_rms_deg", "gaze_error_deg", "backchannel_timing_error_s",
                               "return_degradation", "min_service_interval_h")}

    def rows(n):
        return [{**{k: float(i) for k in limits}, "pass": {k: True for k in limits}} for i in range(n)]

    few, enough = summarise(rows(MIN_TRIALS_FOR_PERCENTILES - 1), limits), summarise(rows(MIN_TRIALS_FOR_PERCENTILES),
                                                                                     limits)
    assert "p5" not in few["gaze_error_deg"] and {"mean", "min", "median", "max"} <= set(few["gaze_error_deg"])
    assert enough["gaze_error_deg"]["p5"] == pytest.approx(np.percentile(range(20), 5))
    report = {"policy": "rule", "trials": MIN_TRIALS_FOR_PERCENTILES, "pass_rate": 1.0, "summary": enough,
              "trials_detail": []}
    assert "| 5 % |" in markdown(report) and "need at least" not in markdown(report)


def test_randomised_twin_draws_within_ranges():
    twin, drawn, noise = randomised_twin(load_ranges(None), np.random.default_rng(0))
    assert all(0.7 <= g <= 1.3 for g in drawn["gain_scale"].values()) and 0 <= drawn["delay_s"] <= 0.03
    assert twin._delay is None or len(twin._delay) == round(drawn["delay_s"] / twin.dt_tick) + 1
    assert 0 <= noise <= 5e-4
    backlash = np.array([drawn["backlash_rad"][n] for n in twin.names])
    assert backlash.shape == (len(twin.names),) and np.all((backlash >= 0) & (backlash <= 0.004))
    assert np.ptp(backlash) > 0  # one draw per gear
    np.testing.assert_array_equal(twin.backlash, backlash)  # and the twin has it
    assert twin._play_x is not None


def test_backlash_is_drawn_last_and_a_zero_range_turns_it_off():
    ranges = load_ranges(None)
    with_backlash = randomised_twin(ranges, np.random.default_rng(5))[1]
    twin, without, _ = randomised_twin({**ranges, "backlash_rad": (0.0, 0.0)}, np.random.default_rng(5))
    # The other parameters keep the draws they had before backlash was randomised.
    assert {k: v for k, v in with_backlash.items() if k != "backlash_rad"} == \
        {k: v for k, v in without.items() if k != "backlash_rad"}
    assert twin._play_x is None and not twin.backlash.any()
    names = list(with_backlash["gain_scale"])
    assert draw_head(ranges, np.random.default_rng(5), names) == with_backlash


BAD_RANGES = [('{"gain": [1, 2]}', "unknown randomisation"), ('{"delay_s": [0.1, 0.0]}', "low <= high"),
              ("{not json", "not a readable JSON"),
              ('{"backlash_rad": [-0.001, 0.002]}', "backlash_rad must be [low, high] with 0 <= low"),
              ('{"backlash_rad": [0, Infinity]}', "backlash_rad must be [low, high]"),
              ('{"backlash_rad": [0, NaN]}', "backlash_rad must be [low, high]"),
              ('{"backlash_rad": 0.002}', "backlash_rad must be [low, high]"),
              ('{"gain_scale": [0, 0]}', "gain_scale must lie within [0.05, 20]"),
              ('{"gain_scale": [1, 1e300]}', "gain_scale must lie within"),
              ('{"sensor_noise_rad": [10, 10]}', "sensor_noise_rad must lie within [0, 0.01]"),
              ('{"delay_s": [1e6, 1e6]}', "delay_s must lie within [0, 0.2]"),
              ('{"armature_scale": [0, 1]}', "armature_scale must lie within"),
              ('{"friction_share": [0, 2]}', "friction_share must lie within"),
              ('{"gain_scale": [true, 1]}', "gain_scale must be [low, high]"),
              ("[1, 2]", "expected an object of name: [low, high]")]
BAD_THRESHOLDS = [('{"tracking": 1.0}', "unknown threshold"), ("[1, 2]", "expected an object of name: limit"),
                  ("{not json", "not a readable JSON thresholds"),
                  ('{"tracking_rms_deg": true}', "threshold tracking_rms_deg must be a finite number"),
                  ('{"gaze_error_deg": -1}', "threshold gaze_error_deg must be in [0, 90]"),
                  ('{"return_degradation": 5}', "threshold return_degradation must be in [0, 1]"),
                  ('{"min_service_interval_h": Infinity}', "must be a finite number")]


@pytest.mark.parametrize("flag, text, match", [("--ranges", t, m) for t, m in BAD_RANGES]
                         + [("--thresholds", t, m) for t, m in BAD_THRESHOLDS]
                         + [("--ranges", b"\x00\x01binary", "a binary file, not a JSON ranges file")])
def test_bad_range_and_threshold_files_fail_with_one_line(tmp_path, capsys, flag, text, match):
    bad = tmp_path / "bad.json"
    bad.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "out"
    assert main(["transfer", "--policy", "rule", "--trials", "1", flag, str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert match in err and str(bad) in err and err.count("\n") == 1
    assert not out.exists()  # nothing written


def test_a_bom_is_accepted_in_a_ranges_file(tmp_path):
    path = tmp_path / "ranges.json"
    path.write_bytes(b"\xef\xbb\xbf" + b'{"delay_s": [0.01, 0.02]}')
    assert load_ranges(path)["delay_s"] == (0.01, 0.02)


def test_interview_log_csv_is_refused_where_it_cannot_be_written(tmp_path, capsys):
    log = tmp_path / "log.csv"
    assert main(["interview", "--patient", "S012", "--out", str(tmp_path / "text"), "--log-csv", str(log)]) == 2
    assert "--log-csv needs --policy" in capsys.readouterr().err
    log.write_text("finished\n")
    assert main(["interview", "--patient", "S012", "--policy", "rule", "--out", str(tmp_path / "loop"),
                 "--log-csv", str(log)]) == 2
    assert "never overwritten" in capsys.readouterr().err
    assert log.read_text() == "finished\n" and not (tmp_path / "loop").exists()


@pytest.mark.slow
def test_a_closed_loop_interview_writes_the_sysid_log_and_the_same_result(tmp_path):
    from twin.transfer import read_log

    log = tmp_path / "loop.csv"
    assert main(["interview", "--patient", "S012", "--policy", "rule", "--out", str(tmp_path / "a"),
                 "--log-csv", str(log)]) == 0
    assert main(["interview", "--patient", "S012", "--policy", "rule", "--out", str(tmp_path / "b")]) == 0
    logs = read_log(log)
    nod = logs["neck_upper_pitch"]
    assert len(logs) == 32 and nod.dt_s == pytest.approx(0.01) and np.ptp(nod.measured_rad) > 0.05
    a, b = (json.loads((tmp_path / d / "result.json").read_text()) for d in "ab")
    for result in (a, b):
        for key in ("wall_s", "real_time_factor"):
            result.pop(key)
    assert a == b  # logging does not change the interview
    assert nod.time_s[-1] == pytest.approx(a["simulated_s"] - 0.01)


def test_a_replay_runs_the_recorded_draw_not_a_fresh_one(recorded, tmp_path, monkeypatch, capsys):
    """The rerun gets the draw from transfer.json (an edited draw reaches the trial) and a rerun that
    differs from the record is reported with exit 3."""
    import control.closed_loop.transfer_test as tt

    report = json.loads((recorded / "transfer.json").read_text())
    row = report["trials_detail"][0]
    row["draw"]["delay_s"] = 0.03
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(report))
    seen = {}

    def fake_trial(controller, k, seed, draw, limits, physics=None):
        seen.update(k=k, seed=seed, draw=draw, physics=physics)
        return {**row, "gaze_error_deg": row["gaze_error_deg"] + 1.0}

    monkeypatch.setattr(tt, "run_trial", fake_trial)
    assert main(["transfer", "--replay-trial", "0", "--from", str(path)]) == 3
    assert seen["draw"] == row["draw"] and seen["physics"] == "fast" and (seen["k"], seen["seed"]) == (0, 0)
    err = capsys.readouterr().err
    assert "differs" in err and "gaze_error_deg" in err and err.count("\n") == 1


def test_overwrite_moves_a_finished_transfer_test_aside_whole(recorded, tmp_path, capsys):
    import shutil

    out = tmp_path / "t"
    shutil.copytree(recorded, out)
    before = (out / "transfer.json").read_bytes()
    assert main(["transfer", "--policy", "rule", "--trials", "1", "--physics", "fast", "--out", str(out),
                 "--overwrite"]) == 0
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("t.replaced-")]
    assert len(aside) == 1 and (aside[0] / "transfer.json").read_bytes() == before
    assert strict_json(out / "transfer.json")["trials"] == 1
