"""System identification recovers hidden actuator parameters from a synthetic log; malformed
logs fail with one line naming the problem."""

from __future__ import annotations

import json

import numpy as np
import pytest

from control.cli import main
from twin.transfer import ActuatorParams, JointLog, LogFormatError, ReplaySim, excitation, read_log, write_log

HIDDEN = ActuatorParams(gain_scale=0.7, damping=0.8, friction=0.15, delay_s=0.03)


def synthetic_log(tmp_path, noise_rad=5e-4):
    cmd = excitation("neck_upper_pitch", seconds=6.0, seed=1)
    measured = ReplaySim("neck_upper_pitch").simulate(cmd, HIDDEN)
    measured = measured + np.random.default_rng(0).normal(0.0, noise_rad, measured.shape)  # a real encoder is noisy
    return write_log(tmp_path / "log.csv", [JointLog(cmd.actuator, cmd.time_s, cmd.target_rad, measured)])


def test_sysid_recovers_hidden_parameters_within_10_percent(tmp_path, capsys):
    path = synthetic_log(tmp_path)
    assert main(["sysid", "--log", str(path), "--out", str(tmp_path / "fit")]) == 0
    fit = json.loads((tmp_path / "fit" / "sysid.json").read_text())["neck_upper_pitch"]
    for name, true in (("gain_scale", 0.7), ("damping", 0.8), ("friction", 0.15), ("delay_s", 0.03)):
        assert fit["params"][name] == pytest.approx(true, rel=0.10), name
    assert fit["residual_rms_rad"] < 1e-3  # down to the encoder noise
    assert "neck_upper_pitch: gain_scale 0.7" in capsys.readouterr().out


def test_log_round_trip_and_command_streams(tmp_path):
    cmd = excitation("jaw_pitch", seconds=1.0)
    write_log(tmp_path / "cmd.csv", [cmd])
    back = read_log(tmp_path / "cmd.csv")["jaw_pitch"]
    assert back.measured_rad is None and np.allclose(back.target_rad, cmd.target_rad) and back.dt_s == pytest.approx(0.01)


@pytest.mark.parametrize("text, match", [
    ("time,actuator,target,measured\n", "header"),
    ("time_s,actuator,target_rad,measured_rad\n0,neck_upper_pitch,0.1\n", "expected 4 fields"),
    ("time_s,actuator,target_rad,measured_rad\n0,neck_upper_pitch,abc,0\n", "must be numbers"),
    ("time_s,actuator,target_rad,measured_rad\n0,neck_upper_pitch,nan,0\n", "non-finite"),
    ("time_s,actuator,target_rad,measured_rad\n0.1,neck_upper_pitch,0,0\n0.0,neck_upper_pitch,0,0\n", "does not increase"),
    ("time_s,actuator,target_rad,measured_rad\n0,elbow,0,0\n", "unknown actuator"),
    ("time_s,actuator,target_rad,measured_rad\n0,neck_upper_pitch,0,0\n0.01,neck_upper_pitch,0,0\n"
     "0.05,neck_upper_pitch,0,0\n", "evenly spaced"),
])
def test_malformed_logs_fail_with_one_line(tmp_path, capsys, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    assert main(["sysid", "--log", str(path)]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1
    with pytest.raises(LogFormatError):
        read_log(path, {"neck_upper_pitch"})


def test_a_command_stream_has_nothing_to_fit(tmp_path, capsys):
    write_log(tmp_path / "cmd.csv", [excitation("neck_upper_pitch", seconds=1.0)])
    assert main(["sysid", "--log", str(tmp_path / "cmd.csv")]) == 2
    assert "nothing to fit" in capsys.readouterr().err
