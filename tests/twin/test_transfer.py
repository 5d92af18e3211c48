"""System identification: the README route (excite, log, fit) recovers a known head within 10 %; a
log that does not excite the actuator is NOT IDENTIFIED (exit 3), never a number; malformed or
absurd logs fail with one line naming the file and field (exit 2) and write nothing."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from control.cli import main
from twin.behaviours import load_script
from twin.transfer import (
    ActuatorParams,
    JointLog,
    ReplaySim,
    UnstableSimulation,
    captured_mujoco_warnings,
    excitation,
    read_log,
    write_log,
)

HIDDEN = ActuatorParams(gain_scale=0.7, damping=0.8, friction=0.15, delay_s=0.03)
HEADER = "time_s,actuator,target_rad,measured_rad\n"


def strict_json(path):
    """The file as JSON, refusing NaN and Infinity (the project writes strict JSON only)."""
    def refuse(constant):
        raise AssertionError(f"{path} holds {constant}")
    return json.loads(path.read_text(), parse_constant=refuse)


def synthetic_log(tmp_path, noise_rad=5e-4):
    cmd = excitation("neck_upper_pitch", seconds=6.0, seed=1)
    measured = ReplaySim("neck_upper_pitch").simulate(cmd, HIDDEN)
    measured = measured + np.random.default_rng(0).normal(0.0, noise_rad, measured.shape)  # a real encoder is noisy
    return write_log(tmp_path / "log.csv", [JointLog(cmd.actuator, cmd.time_s, cmd.target_rad, measured)])


def test_sysid_recovers_hidden_parameters_within_10_percent(tmp_path, capsys):
    path = synthetic_log(tmp_path)
    assert main(["sysid", "--log", str(path), "--out", str(tmp_path / "fit")]) == 0
    fit = strict_json(tmp_path / "fit" / "sysid.json")["neck_upper_pitch"]
    assert fit["identified"] and fit["reasons"] == []
    for name, true in (("gain_scale", 0.7), ("damping", 0.8), ("friction", 0.15), ("delay_s", 0.03)):
        assert fit["params"][name] == pytest.approx(true, rel=0.10), name
    assert fit["residual_rms_rad"] < 1e-3  # down to the encoder noise
    assert fit["noise_floor_rad"] == pytest.approx(5e-4, rel=0.2)  # estimated from the log itself
    out = capsys.readouterr().out
    assert "neck_upper_pitch: identified" in out and re.search(r"gain_scale 0\.(69|70)", out)
    # A finished fit is never overwritten.
    assert main(["sysid", "--log", str(path), "--out", str(tmp_path / "fit")]) == 2
    assert "never overwritten" in capsys.readouterr().err


def test_readme_route_excite_log_fit_recovers_the_known_head(tmp_path, capsys, monkeypatch):
    """The README's walk-through, literally: excite, run with known parameters and --log-csv, sysid
    --truth: every parameter within 10 % of the truth, printed beside it. On the model's own
    (accurate) physics, as a user runs it."""
    monkeypatch.delenv("AMECA_SIM_PHYSICS", raising=False)
    script, head, log = tmp_path / "excite.json", tmp_path / "head.json", tmp_path / "excite.csv"
    assert main(["twin", "excite", "--actuator", "neck_upper_pitch", "--out", str(script)]) == 0
    head.write_text(json.dumps({"delay_s": 0.02, "sensor_noise_rad": 0.0005,
                                "actuators": {"neck_upper_pitch": {"gain_scale": 0.8, "damping": 0.7,
                                                                   "friction": 0.1}}}))
    assert main(["twin", "run", "--script", str(script), "--params", str(head), "--out", str(tmp_path / "run"),
                 "--log-csv", str(log)]) == 0
    assert main(["sysid", "--log", str(log), "--actuator", "neck_upper_pitch", "--truth", str(head),
                 "--out", str(tmp_path / "fit")]) == 0
    fit = strict_json(tmp_path / "fit" / "sysid.json")["neck_upper_pitch"]
    assert fit["identified"] and fit["truth"] == {"gain_scale": 0.8, "damping": 0.7, "friction": 0.1, "delay_s": 0.02}
    for name, true in fit["truth"].items():
        assert fit["params"][name] == pytest.approx(true, rel=0.10), name
    out = capsys.readouterr().out
    assert "truth 0.8000" in out and "error" in out
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["params"]["actuators"]["neck_upper_pitch"]["gain_scale"] == 0.8  # the run says what head it had


@pytest.mark.slow
def test_the_readme_sysid_block_runs_as_written(tmp_path):
    """The README's excite / log / fit commands, copied out of README.md and run by bash."""
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = next(b for b in readme.split("```bash\n")[1:] if "ameca-sim twin excite" in b).split("```")[0]
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    done = subprocess.run(["bash", "-e", "-c", block], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    fit = strict_json(tmp_path / "runs" / "sysid" / "sysid.json")["neck_upper_pitch"]
    assert fit["identified"]
    for name, true in fit["truth"].items():
        assert fit["params"][name] == pytest.approx(true, rel=0.10), name
    assert "truth 0.8000" in done.stdout


def test_the_log_is_the_twins_setpoints_and_angles(tmp_path):
    """--log-csv holds every actuator at the control rate: the setpoint the servo held and the
    angle when it was sent; replayed on the nominal model it reproduces the angles (a nod) exactly."""
    log = tmp_path / "listen.csv"
    assert main(["twin", "run", "--script", "listening", "--seconds", "3", "--out", str(tmp_path / "run"),
                 "--log-csv", str(log)]) == 0
    logs = read_log(log)
    assert len(logs) == 32 and all(len(v.time_s) == 300 and v.dt_s == pytest.approx(0.01) for v in logs.values())
    nod = logs["neck_upper_pitch"]
    sim = ReplaySim("neck_upper_pitch", others={k: v for k, v in logs.items() if k != "neck_upper_pitch"})
    replayed = sim.simulate(nod, ActuatorParams(1.0, sim.nominal.damping, 0.0, 0.0))
    assert np.ptp(nod.measured_rad) > 0.01 and np.max(np.abs(replayed - nod.measured_rad)) < 1e-6
    assert main(["twin", "run", "--script", "listening", "--seconds", "1", "--out", str(tmp_path / "again"),
                 "--log-csv", str(log)]) == 2  # a finished log is never overwritten


@pytest.fixture(scope="module")
def listening(tmp_path_factory):
    """Six seconds of the listening script with a realistic encoder (0.5 mrad), logged as CSV,
    and the same run's log.npz converted the naive way (the planned reference as the setpoint)."""
    root = tmp_path_factory.mktemp("listening")
    (root / "noise.json").write_text('{"sensor_noise_rad": 0.0005}')
    assert main(["twin", "run", "--script", "listening", "--seconds", "6", "--params", str(root / "noise.json"),
                 "--out", str(root / "run"), "--log-csv", str(root / "listen.csv")]) == 0
    npz = np.load(root / "run" / "log.npz")
    k = list(npz["names"]).index("neck_upper_pitch")
    write_log(root / "naive.csv", [JointLog("neck_upper_pitch", npz["t"], npz["ref"][:, k], npz["q"][:, k])])
    return root


@pytest.mark.parametrize("log, actuator, reason", [
    ("listen.csv", "jaw_pitch", "does not excite jaw_pitch"),  # never moves while listening: no fit tried
    ("naive.csv", "neck_upper_pitch", "sits on its bound"),  # the planned reference is not the setpoint
    pytest.param("listen.csv", "neck_upper_pitch", "damping is not determined",  # small nods, a real encoder
                 marks=pytest.mark.slow)])
def test_a_log_without_excitation_is_not_identified(listening, tmp_path, capsys, log, actuator, reason):
    out = tmp_path / "fit"
    code = main(["sysid", "--log", str(listening / log), "--actuator", actuator, "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 3
    assert f"NOT IDENTIFIED: {actuator}" in captured.err and captured.err.count("\n") == 1
    assert f"{actuator}: NOT IDENTIFIED" in captured.out and "not identified:" in captured.out
    fit = strict_json(out / "sysid.json")[actuator]  # recorded, marked, no Infinity (inf errors are null)
    assert fit["identified"] is False and "params" not in fit and "unidentified_fit" in fit
    assert any(reason in r for r in fit["reasons"]), fit["reasons"]


def test_a_bom_header_is_accepted(tmp_path):
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + (HEADER + "0,jaw_pitch,0,0\n0.01,jaw_pitch,0,0\n0.02,jaw_pitch,0,0\n").encode())
    assert len(read_log(path)["jaw_pitch"].time_s) == 3


BAD_LOGS = [
    ("time,actuator,target,measured\n", "header"),
    (HEADER + "0,neck_upper_pitch,0.1\n", "expected 4 fields"),
    (HEADER + "0,neck_upper_pitch,abc,0\n", "must be numbers"),
    (HEADER + "0,neck_upper_pitch,nan,0\n", "target_rad: non-finite"),
    (HEADER + "0.1,neck_upper_pitch,0,0\n0.0,neck_upper_pitch,0,0\n", "does not increase"),
    (HEADER + "0,elbow,0,0\n", "unknown actuator"),
    (HEADER + "0,neck_upper_pitch,0,0\n0.01,neck_upper_pitch,0,0\n0.05,neck_upper_pitch,0,0\n", "evenly spaced"),
    (HEADER + "0,neck_upper_pitch,0,0\n0.01,neck_upper_pitch,1e308,0\n0.02,neck_upper_pitch,0,0\n",
     "line 3: target_rad 1e+308 is beyond"),
    (HEADER + "0,neck_upper_pitch,0,0\n0.01,neck_upper_pitch,0,1e308\n0.02,neck_upper_pitch,0,0\n",
     "line 3: measured_rad 1e+308 is beyond"),
    (HEADER + "0,neck_upper_pitch,0,0\n0.01,neck_upper_pitch,0,-Infinity\n", "measured_rad: non-finite"),
    (HEADER + "0,neck_upper_pitch,0,0\n0.01,neck_upper_pitch,4,0\n", "target_rad 4 is beyond"),  # degrees?
    (HEADER + "0,jaw_pitch,0,0\n86400,jaw_pitch,0,0\n172800,jaw_pitch,0,0\n", "time_s: samples 86400 s apart"),
    (HEADER + "".join(f"{t * 0.5},jaw_pitch,0,0\n" for t in range(1300)), "time_s: 650 s of log"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "a binary file, not a CSV log"),
    (b"time_s,actuator,target_rad,measured_rad\n0,jaw_pitch,0,\xb5\n", "not UTF-8 text (byte"),
]


@pytest.mark.parametrize("text, match", BAD_LOGS)
def test_malformed_logs_fail_with_one_line_and_write_nothing(tmp_path, capsys, text, match):
    path = tmp_path / "bad.csv"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "fit"
    assert main(["sysid", "--log", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and str(path) in err
    assert not out.exists()


def test_bad_truth_files_fail_with_one_line(tmp_path, capsys):
    path = synthetic_log(tmp_path)
    for text, match in (('{"actuators": {"neck_upper_pitch": {"gain_scale": true}}}', "gain_scale must be a finite"),
                        ('{"actuators": {"neck_upper_pitch": {"gain_scale": 1e300}}}', "gain_scale must be in"),
                        ('{"actuators": {"neck_upper_pitch": {"friction": -1}}}', "friction must be in"),
                        ('{"delay_s": 86400}', "delay_s must be in"), ('{"delay_s": 0.015}', "multiple of"),
                        ('{"sensor_noise_rad": 1}', "sensor_noise_rad must be in"),
                        ('{"actuators": {"elbow": {}}}', "unknown actuator"), ("[1]", "expected an object")):
        truth = tmp_path / "truth.json"
        truth.write_text(text)
        assert main(["sysid", "--log", str(path), "--truth", str(truth), "--out", str(tmp_path / "fit")]) == 2
        err = capsys.readouterr().err
        assert match in err and str(truth) in err and err.count("\n") == 1, text
        assert not (tmp_path / "fit").exists()


def test_log_round_trip_and_command_streams(tmp_path):
    cmd = excitation("jaw_pitch", seconds=1.0)
    write_log(tmp_path / "cmd.csv", [cmd])
    back = read_log(tmp_path / "cmd.csv")["jaw_pitch"]
    assert back.measured_rad is None and np.allclose(back.target_rad, cmd.target_rad) and back.dt_s == pytest.approx(0.01)
    with pytest.raises(ValueError, match="non-finite"):  # nothing non-finite is ever written
        write_log(tmp_path / "nan.csv", [JointLog("jaw_pitch", cmd.time_s, cmd.target_rad * np.nan, None)])
    assert not (tmp_path / "nan.csv").exists()


def test_a_command_stream_has_nothing_to_fit(tmp_path, capsys):
    write_log(tmp_path / "cmd.csv", [excitation("neck_upper_pitch", seconds=1.0)])
    assert main(["sysid", "--log", str(tmp_path / "cmd.csv")]) == 2
    assert "nothing to fit" in capsys.readouterr().err


def test_an_unstable_replay_is_an_error_not_a_result(capfd):
    """MuJoCo's instability warnings (here: a 1e308 setpoint, which read_log refuses) are caught,
    not printed, and end the replay with UnstableSimulation."""
    cmd = excitation("neck_upper_pitch", seconds=1.0)
    cmd.target_rad[50:] = 1e308
    sim = ReplaySim("neck_upper_pitch")
    with captured_mujoco_warnings() as warnings, pytest.raises(UnstableSimulation, match="went unstable"):
        sim.simulate(cmd, ActuatorParams())
    assert warnings and "unstable" in warnings[0] and capfd.readouterr().err == ""
    assert sim.data.warning[mujoco.mjtWarning.mjWARN_BADCTRL].number > 0


def test_excite_writes_a_script_twin_run_accepts(tmp_path, capsys):
    out = tmp_path / "excite.json"
    assert main(["twin", "excite", "--actuator", "jaw_pitch", "--seconds", "5", "--seed", "3", "--out", str(out)]) == 0
    script = load_script(out, frozenset({"jaw_pitch"}))
    assert script.duration_s == 5.0 and {c.actuator for c in script.commands} == {"jaw_pitch"}
    targets = [c.target_rad for c in script.commands]
    assert all(-0.042 <= t <= 0.342 for t in targets) and np.ptp(targets) > 0.05  # inside the soft range, moving
    assert main(["twin", "excite", "--actuator", "jaw_pitch", "--out", str(out)]) == 2  # never overwritten
    assert main(["twin", "excite", "--actuator", "elbow", "--out", str(tmp_path / "x.json")]) == 2
    assert "unknown actuator" in capsys.readouterr().err and not (tmp_path / "x.json").exists()
