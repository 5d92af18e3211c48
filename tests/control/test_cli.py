"""The ameca-sim command line: files written, one-line errors with exit status 2."""

import json
import resource
import shutil
import subprocess
import sys

import numpy as np
import pytest

from control.cli import main
from twin.run import MAX_LOG_ROWS, auto_log_hz, run_script_to_dir


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "control.cli", *args], capture_output=True, text=True)


def test_twin_run_writes_logs_and_wear_report(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["twin", "run", "--script", "speaking", "--seconds", "4", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"config.json", "log.npz", "events.jsonl", "tracking.json", "wear.json", "wear.md", "wear.png"} <= names
    assert not [n for n in names if n.endswith(".tmp")]
    log = np.load(out / "log.npz")
    assert log["q"].shape == (400, 32) and len(log["names"]) == 32
    tracking = json.loads((out / "tracking.json").read_text())
    assert tracking["tracking_rms_deg_max"] < 0.5
    wear = json.loads((out / "wear.json").read_text())
    assert set(wear["actuators"]) == set(log["names"].tolist())
    assert "tracking_rms_deg_max:" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, message",
    [
        (["twin", "run", "--script", "dancing", "--out", "x"], "unknown script 'dancing'"),
        (["twin", "run", "--script", "listening", "--seconds", "-3", "--out", "x"], "expected a positive finite number"),
        (["twin", "run", "--script", "listening", "--seconds", "inf", "--out", "x"], "expected a positive finite number"),
        (["twin", "fly"], "invalid choice: 'fly'"),
        (["render3d"], "invalid choice: 'render3d'"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, message, tmp_path):
    result = subprocess.run([sys.executable, "-m", "control.cli", *args], capture_output=True, text=True,
                            cwd=tmp_path)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip() and "GLFWError" not in line
             and "warnings.warn" not in line]
    assert len(lines) == 1 and message in lines[0], result.stderr


def test_malformed_script_file_names_the_command(tmp_path):
    script = tmp_path / "bad.json"
    script.write_text(json.dumps({"commands": [{"t": 0, "cmd": "nod", "count": "two"}]}))
    result = run_cli("twin", "run", "--script", str(script), "--out", str(tmp_path / "o"))
    assert result.returncode == 2
    assert "command #0 (nod): count must be an integer" in result.stderr
    assert not (tmp_path / "o" / "wear.json").exists()


def test_bench_twin_prints_name_value_lines(capsys):
    assert main(["bench", "twin", "--seconds", "1", "--repeats", "1"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split(":")[0] for line in lines if not line.startswith(" ")] == ["accurate (the default)", "fast"]
    values = [dict(line.strip().split(": ") for line in lines[k + 1:k + 6]) for k in (0, 6)]
    for block in values:
        assert {"twin_real_time_factor", "raw_rollout_real_time_factor", "full_loop_cost_vs_raw_physics",
                "joint_deviation_vs_1ms_reference_rad"} <= set(block)
        assert all(float(v.split()[0]) > 0 for v in block.values())
    # The default physics is the accurate one: within 1e-3 rad of the 1 ms reference.
    assert float(values[0]["joint_deviation_vs_1ms_reference_rad"]) < 1e-3


def test_long_runs_decimate_the_log():
    assert auto_log_hz(60.0) == 100.0
    eight_hours = 8 * 3600.0
    assert auto_log_hz(eight_hours) * eight_hours <= MAX_LOG_ROWS + 1


@pytest.mark.slow
def test_eight_hour_listening_run_stays_under_one_gigabyte(tmp_path):
    run_script_to_dir("listening", tmp_path, seconds=8 * 3600.0)
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert peak_kib < 1024 * 1024, f"peak resident memory {peak_kib / 1024:.0f} MiB"


def test_snapshot_renders_or_skips(tmp_path):
    from twin.render import RenderUnavailable, check_gl

    try:
        check_gl()
    except RenderUnavailable as exc:
        pytest.skip(f"rendering impossible here: {exc}")
    out = tmp_path / "head.png"
    assert main(["twin", "snapshot", "--out", str(out), "--size", "160x120"]) == 0
    import imageio.v3 as iio

    image = iio.imread(out)
    assert image.shape == (120, 320, 3)
    assert image.std() > 10  # not a blank frame


def _skip_without_gl():
    from twin.render import RenderUnavailable, check_gl

    try:
        check_gl()
    except RenderUnavailable as exc:
        pytest.skip(f"rendering impossible here: {exc}")


def test_render_writes_a_decodable_deterministic_video(tmp_path, capsys):
    _skip_without_gl()
    import imageio.v3 as iio

    outs = []
    for name in ("a.mp4", "b.mp4"):
        out = tmp_path / name
        assert main(["render", "--patient", "S012", "--seconds", "1.5", "--fps", "8", "--size", "320x180",
                     "--seed", "4", "--out", str(out)]) == 0
        outs.append(out)
    frames = [np.stack(list(iio.imiter(o))) for o in outs]
    assert frames[0].shape == (12, 180, 320, 3)
    assert frames[0].std() > 10  # not blank
    np.testing.assert_array_equal(frames[0], frames[1])  # same seed, same frames
    assert "12 frames at 8 fps" in capsys.readouterr().out


def test_render_with_a_policy_plays_the_closed_loop_session(tmp_path, capsys):
    _skip_without_gl()
    import json

    import imageio.v3 as iio

    from control.closed_loop.video import PolicyDriver

    out = tmp_path / "loop.mp4"
    posed = []
    original = PolicyDriver.robot_angles

    def spy(self, t):
        posed.append(t)
        return original(self, t)

    import control.closed_loop.video

    control.closed_loop.video.PolicyDriver.robot_angles = spy
    try:
        assert main(["render", "--patient", "S012", "--policy", "reference", "--seconds", "1.5", "--fps", "8",
                     "--size", "320x180", "--no-audio", "--out", str(out)]) == 0
    finally:
        control.closed_loop.video.PolicyDriver.robot_angles = original
    assert posed == pytest.approx([k / 8 for k in range(12)])  # every frame posed from the session's log
    assert np.stack(list(iio.imiter(out))).shape == (12, 180, 320, 3)
    session = tmp_path / "loop"
    result = json.loads((session / "result.json").read_text())
    assert result["policy"] == "reference" and len(result["steps"]) == 25
    assert (session / "transcript.md").exists() and (session / "wear.md").exists()
    assert "closed-loop interview of S012 under reference" in capsys.readouterr().out
    # The frames pose the robot as the session's twin logged it.
    driver = PolicyDriver("reference", "S012", seed=0, items=1)
    k = len(driver._log_t) // 3
    np.testing.assert_allclose(driver.robot_angles(float(driver._log_t[k])), driver._log_q[k], atol=1e-12)
    assert driver.duration_s == pytest.approx(driver.item_starts[1][0] + 1.0)
    assert driver.result["return"] == pytest.approx(result["return"])


def test_render_with_an_unusable_policy_fails_clearly(tmp_path, capsys):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    assert main(["render", "--patient", "S012", "--policy", str(bad), "--out", str(tmp_path / "x.mp4")]) == 2
    assert "not a readable checkpoint" in capsys.readouterr().err and not (tmp_path / "x.mp4").exists()
    for argv, message in ((["--appearance", "nobody"], "unknown appearance"), (["--out", str(tmp_path / "x.avi")],
                                                                               "must end in .mp4 or .gif"),
                          (["--session-out", str(tmp_path / "s")], "--session-out needs --policy")):
        args = ["render", "--patient", "S012", "--out", str(tmp_path / "x.mp4")] + argv
        if "--session-out" not in argv:
            args += ["--policy", "reference"]
        assert main(args) == 2
        assert message in capsys.readouterr().err


def test_render_without_gl_fails_with_the_clear_error(tmp_path, monkeypatch):
    import twin.render as render

    def no_gl(model, width, height):
        raise render.RenderUnavailable("no OpenGL context for off-screen rendering (tried egl: x; osmesa: y)")

    monkeypatch.setattr(render, "make_renderer", no_gl)
    result_code = main(["render", "--patient", "S012", "--seconds", "0.5", "--fps", "4", "--size", "320x180",
                        "--out", str(tmp_path / "x.mp4")])
    assert result_code == 2
    assert not (tmp_path / "x.mp4").exists()


def test_bench_render_prints_the_ratio(capsys):
    _skip_without_gl()
    assert main(["bench", "render", "--frames", "3", "--size", "320x180"]) == 0
    values = dict(line.split(": ") for line in capsys.readouterr().out.strip().splitlines())
    assert {"composite_frames_per_second", "bare_renderer_frames_per_second", "pipeline_cost_vs_bare_render"} <= set(values)


def test_bench_perception_prints_the_per_turn_cost(capsys):
    _skip_without_gl()
    assert main(["bench", "perception", "--frames", "8", "--loop-turns", "2"]) == 0
    values = dict(line.split(": ", 1) for line in capsys.readouterr().out.strip().splitlines())
    assert float(values["video_ms_per_turn"]) > 0 and 0 < float(values["extract_share_of_video"]) < 1
    if shutil.which("espeak-ng"):  # speech is timed too, the whole turn's cost printed, and the loop's
        assert float(values["audio_ms_per_turn"]) > 0
        assert float(values["perception_ms_per_turn"]) >= float(values["video_ms_per_turn"])
        assert int(values["loop_cold_units_voiced"]) > 0 and int(values["loop_warm_units_voiced"]) == 0
        assert float(values["loop_warm_perception_ms_per_turn"]) > float(values["loop_warm_video_ms_per_turn"]) > 0
    else:
        assert "espeak-ng is not installed" in values["audio"]
    assert main(["bench", "perception", "--frames", "4"]) == 2  # fewer than one turn's frames
    assert main(["bench", "perception", "--loop-turns", "-1"]) == 2


def test_every_option_has_a_help_text():
    import argparse

    from control.cli import build_parser

    missing = []

    def walk(parser, path):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, [*path, name])
            elif action.option_strings and not action.help:
                missing.append(f"{' '.join(path)} {action.option_strings[0]}")

    walk(build_parser(), [])
    assert not missing, missing
