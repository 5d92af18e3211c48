"""transfer: randomised heads against thresholds; bad range or threshold files fail clearly."""

from __future__ import annotations

import json

import numpy as np

from control.cli import main
from twin.transfer import load_ranges, randomised_twin


def test_transfer_writes_distributions_and_pass_fail(tmp_path, capsys):
    ranges = tmp_path / "ranges.json"
    ranges.write_text(json.dumps({"delay_s": [0.02, 0.02], "gain_scale": [0.9, 1.1], "backlash_rad": [0.003, 0.003]}))
    assert main(["transfer", "--policy", "rule", "--trials", "1", "--ranges", str(ranges), "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "transfer.json").read_text())
    trial = report["trials_detail"][0]
    assert trial["delay_s"] == 0.02 and set(trial["pass"]) == set(report["thresholds"])
    assert len(trial["backlash_rad"]) == 32 and set(trial["backlash_rad"].values()) == {0.003}
    assert report["ranges"]["backlash_rad"] == [0.003, 0.003]
    assert report["summary"]["tracking_rms_deg"]["mean"] > 0
    assert "pass rate" in (tmp_path / "transfer.md").read_text()


def test_randomised_twin_draws_within_ranges():
    twin, drawn, noise = randomised_twin(load_ranges(None), np.random.default_rng(0))
    assert all(0.7 <= g <= 1.3 for g in drawn["gain_scale"]) and 0 <= drawn["delay_s"] <= 0.03
    assert twin._delay is None or len(twin._delay) == round(drawn["delay_s"] / twin.dt_tick) + 1
    assert 0 <= noise <= 5e-4
    backlash = np.array(drawn["backlash_rad"])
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


def test_bad_range_and_threshold_files_fail_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    for text, match in (('{"gain": [1, 2]}', "unknown randomisation"), ('{"delay_s": [0.1, 0.0]}', "low <= high"),
                        ("{not json", "not a readable JSON"),
                        ('{"backlash_rad": [-0.001, 0.002]}', "backlash_rad must be [low, high] with 0 <= low"),
                        ('{"backlash_rad": [0, Infinity]}', "backlash_rad must be [low, high]"),
                        ('{"backlash_rad": [0, NaN]}', "backlash_rad must be [low, high]"),
                        ('{"backlash_rad": 0.002}', "backlash_rad must be [low, high]")):
        bad.write_text(text)
        assert main(["transfer", "--policy", "rule", "--trials", "1", "--ranges", str(bad), "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1
    bad.write_text('{"tracking": 1.0}')
    assert main(["transfer", "--policy", "rule", "--trials", "1", "--thresholds", str(bad), "--out", str(tmp_path)]) == 2
    assert "unknown threshold" in capsys.readouterr().err
    for text, match in (("[1, 2]", "expected an object of name: limit"), ("{not json", "not a readable JSON thresholds")):
        bad.write_text(text)  # a thresholds file that is not an object is refused, not ignored
        assert main(["transfer", "--policy", "rule", "--trials", "1", "--thresholds", str(bad),
                     "--out", str(tmp_path)]) == 2
        assert match in capsys.readouterr().err
    bad.write_text("[1, 2]")
    assert main(["transfer", "--policy", "rule", "--trials", "1", "--ranges", str(bad), "--out", str(tmp_path)]) == 2
    assert "expected an object of name: [low, high]" in capsys.readouterr().err
