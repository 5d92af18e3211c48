"""Tracking, eye-head coordination and limits of the twin on the shipped scripts."""

import copy
import math

import mujoco
import numpy as np
import pytest

from twin import behaviours as bh
from twin.behaviours import builtin_script_names, load_script
from twin.run import limit_usage
from twin.runtime import Twin, default_model_path

PATIENT = (1.1, 0.0, 1.17)


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(default_model_path()))


def make_twin(model, **kwargs):
    return Twin.create(model=model, **kwargs)


@pytest.fixture(scope="module")
def script_runs(model):
    runs = {}
    for name in builtin_script_names():
        twin = make_twin(model)
        twin.run_script(load_script(name, frozenset(twin.names)))
        runs[name] = (twin, twin.log())
    return runs


def test_builtin_scripts_are_shipped():
    assert {"listening", "gaze_shifts", "speaking"} <= set(builtin_script_names())


@pytest.mark.parametrize("name", ["listening", "gaze_shifts", "speaking"])
def test_tracking_error_under_half_a_degree(script_runs, name):
    twin, log = script_runs[name]
    rms = twin.tracking_rms_deg()
    assert max(rms.values()) < 0.5, sorted(rms.items(), key=lambda kv: -kv[1])[:3]
    # The statistic is real: the recorded log gives the same figure.
    err = np.degrees(np.sqrt(np.mean((log["ref"] - log["q"]) ** 2, axis=0)))
    np.testing.assert_allclose(err, list(rms.values()), rtol=1e-9, atol=1e-12)
    assert np.ptp(log["q"], axis=0).max() > 0.1  # something actually moved


@pytest.mark.parametrize("name", ["listening", "gaze_shifts", "speaking"])
def test_references_respect_velocity_acceleration_and_jerk_limits(script_runs, name):
    twin, log = script_runs[name]
    usage = limit_usage(log, twin)
    for kind, per_joint in usage.items():
        assert max(per_joint.values()) <= 1.0 + 1e-6, (kind, max(per_joint.items(), key=lambda kv: kv[1]))
    assert np.all(log["ref"] >= twin.limits["lo"]) and np.all(log["ref"] <= twin.limits["hi"])
    # Positions agree with the logged velocities and accelerations (no hidden jumps): for
    # piecewise-constant jerk, dq = (v0 + v1) dt / 2 - (a1 - a0) dt^2 / 12 within a segment.
    dt = np.diff(log["t"])[:, None]
    dq = np.diff(log["ref"], axis=0)
    predicted = 0.5 * (log["ref_v"][1:] + log["ref_v"][:-1]) * dt - np.diff(log["ref_a"], axis=0) * dt**2 / 12
    jump = np.abs(dq - predicted) / dt
    # A profile switch inside a tick leaves a residual under j_max dt^2 / 8; a jump is far larger.
    bound = twin.limits["max_jerk"] * twin.dt_tick**2 / 8
    assert np.all(jump <= bound), (jump / bound).max()


def test_gaze_shift_settles_within_one_degree_and_eyes_lead_the_neck(model):
    twin = make_twin(model)
    twin.schedule(bh.GazeAt(0.0, PATIENT))
    twin.run(1.5)
    target = (0.9, 0.55, 1.3)  # about 35 deg to the side and up
    twin.schedule(bh.GazeAt(twin.time, target))
    t0 = twin.time
    twin.run(2.0)
    assert twin.gaze_error_deg(target) < 1.0
    log = twin.log()
    after = log["t"] > t0 - 1e-9
    t, ref_v = log["t"][after], log["ref_v"][after]
    eye = twin.index["eye_left_yaw"]
    neck = twin.index["neck_yaw"]
    eye_start = t[np.argmax(np.abs(ref_v[:, eye]) > 1e-3)]
    neck_start = t[np.argmax(np.abs(ref_v[:, neck]) > 1e-3)]
    assert eye_start < neck_start - 0.03, (eye_start, neck_start)
    # And the neck did take part of a shift this large.
    assert abs(twin.joint_angles()[neck]) > math.radians(10)


@pytest.mark.parametrize("distance_m", [3.0, 5.0])
def test_vor_counter_rotation_gain_during_neck_motion(model, distance_m):
    twin = make_twin(model)
    target = np.array([0.1 + distance_m, 0.0, 1.2])
    twin.schedule(bh.GazeAt(0.0, tuple(target)))
    twin.run(1.5)

    def wanted_eye_yaw():  # eye-in-head yaw that points the left eye at the target
        head, eye = twin.data.body("head"), twin.data.body("eye_left")
        v = head.xmat.reshape(3, 3).T @ (target - eye.xpos)
        return math.atan2(v[1], v[0])

    q0, w0 = twin.joint_angles(), wanted_eye_yaw()
    twin.schedule(bh.SetJoint(twin.time, "neck_yaw", 0.35))
    errors = []
    for _ in range(150):
        twin.step()
        errors.append(twin.gaze_error_deg(target))
    q1, w1 = twin.joint_angles(), wanted_eye_yaw()
    neck = q1[twin.index["neck_yaw"]] - q0[twin.index["neck_yaw"]]
    eye = q1[twin.index["eye_left_yaw"]] - q0[twin.index["eye_left_yaw"]]
    assert abs(neck) > 0.3
    # The eyes sit in front of the neck's axis, so a target at a finite distance needs a gain
    # a little above 1 (1.03 at 3 m): the achieved gain is held to the geometric one.
    gain, geometric = -eye / neck, -(w1 - w0) / neck
    assert 1.0 < geometric < 1.05
    assert abs(gain / geometric - 1.0) <= 0.03, (gain, geometric)
    # The gaze stays on target while the head turns at up to 2 rad/s (a brief slip at the
    # turn's onset, well under human VOR retinal slip at such speeds).
    assert max(errors) < 1.5 and np.mean(errors) < 0.5, (max(errors), np.mean(errors))


def test_same_seed_same_run_and_other_seed_differs(model):
    logs = []
    for seed in (3, 3, 4):
        twin = make_twin(model, seed=seed)
        twin.run_script(load_script("listening", frozenset(twin.names)), seconds=8.0)
        logs.append(twin.log()["q"])
    np.testing.assert_array_equal(logs[0], logs[1])
    assert not np.array_equal(logs[0], logs[2])


def test_out_of_range_set_is_clamped_and_logged(model):
    twin = make_twin(model)
    twin.schedule(bh.SetJoint(0.0, "jaw_pitch", 5.0))
    twin.run(1.0)
    i = twin.index["jaw_pitch"]
    assert twin.reference[i] == pytest.approx(twin.soft_hi[i])
    assert twin.joint_angles()[i] <= twin.limits["hi"][i]
    assert any(e["event"] == "clamp" and e["actuators"] == ["jaw_pitch"] for e in twin.events)


def test_bad_commands_raise_clear_errors(model):
    twin = make_twin(model)
    with pytest.raises(bh.CommandError, match="point.x must be finite"):
        twin.schedule(bh.GazeAt(0.0, (math.nan, 0.0, 1.0)))
    with pytest.raises(bh.CommandError, match="unknown actuator 'tail'"):
        twin.schedule(bh.SetJoint(0.0, "tail", 0.1))
    with pytest.raises(bh.CommandError, match="frequency_hz must be finite"):
        twin.schedule(bh.Nod(0.0, 0.1, 2, math.inf))
    with pytest.raises(ValueError, match="seconds must be finite"):
        twin.run(math.nan)


def _settle(twin, actuator, target, seconds=1.5):
    """Move ``actuator`` to ``target`` and run; per tick the setpoint computed, the one the
    servo got (after the gear play) and the joint angle."""
    i = twin.index[actuator]
    twin.schedule(bh.SetJoint(twin.time, actuator, target))
    rows = []
    for _ in range(round(seconds / twin.dt_tick)):
        twin.step()
        rows.append((twin._play_x[i], twin.data.ctrl[twin._act][i], twin.joint_angles()[i]))
    return np.array(rows).T


def test_backlash_is_a_play_between_setpoint_and_servo(model):
    b, half = 0.02, 0.01
    twin = make_twin(model)
    twin.set_backlash(b)
    np.testing.assert_array_equal(twin.backlash, np.full(len(twin.names), b))
    # Approached from below, the gear output trails the command by half the play (the furthest
    # setpoint, feed-forward overshoot included, less b/2).
    x, ctrl, q = _settle(twin, "neck_yaw", 0.1)
    assert ctrl[-1] == pytest.approx(x.max() - half, abs=1e-12)
    assert ctrl[-1] == pytest.approx(0.1 - half, abs=2e-3) and q[-1] == pytest.approx(ctrl[-1], abs=2e-4)
    # A reversal smaller than the play only crosses the gap: the servo target and joint stay put.
    held = ctrl[-1]
    x, ctrl, q = _settle(twin, "neck_yaw", 0.1 - 0.6 * b)
    assert x[-1] == pytest.approx(0.1 - 0.6 * b, abs=1e-4)  # the command did reverse
    assert np.max(np.abs(ctrl - held)) < 1e-9 and np.max(np.abs(q - held)) < 2e-4
    # A larger one moves it, trailing by half the play on the other flank.
    x, ctrl, q = _settle(twin, "neck_yaw", 0.05)
    assert ctrl[-1] == pytest.approx(x.min() + half, abs=1e-12)
    assert ctrl[-1] == pytest.approx(0.05 + half, abs=2e-3) and q[-1] == pytest.approx(ctrl[-1], abs=2e-4)
    assert held - q[-1] > 0.02  # it did move


def test_backlash_zero_is_bit_identical_and_joints_without_play_get_the_setpoint(model):
    script = load_script("speaking", frozenset(make_twin(model).names))
    runs = []
    for backlash in (None, 0.0, np.zeros(32), 0.004):
        twin = make_twin(model)
        if backlash is not None:
            twin.set_backlash(backlash)
            assert (twin._play_x is None) == (not np.any(backlash))  # off: no work in the hot path
        twin.run_script(script, seconds=2.0)
        runs.append((twin.log()["q"], twin.data.ctrl.copy()))
    for q, ctrl in runs[1:3]:
        np.testing.assert_array_equal(q, runs[0][0])
        np.testing.assert_array_equal(ctrl, runs[0][1])
    assert not np.array_equal(runs[3][0], runs[0][0])  # and the play does act


def test_backlash_per_actuator_leaves_joints_without_play_exactly_on_their_setpoint(model):
    twin = make_twin(model)
    yaw, jaw = twin.index["neck_yaw"], twin.index["jaw_yaw"]
    twin.set_backlash(np.where(np.arange(len(twin.names)) == yaw, 0.01, 0.0))
    twin.schedule(bh.SetJoint(0.0, "neck_yaw", 0.2))
    pitch = twin.index["jaw_pitch"]
    # Their feed-forward overshoots the range, above and below.
    twin.schedule(bh.SetJoint(0.0, "jaw_yaw", 5.0))
    twin.schedule(bh.SetJoint(0.0, "jaw_pitch", -5.0))
    gaps, jaw_x = [], []
    for _ in range(150):
        twin.step()
        gap = twin.data.ctrl[twin._act] - twin._play_x
        assert np.all(np.delete(gap, yaw) == 0.0)  # not even the range clip touches them
        gaps.append(abs(gap[yaw]))
        jaw_x.append(twin._play_x[[jaw, pitch]])
    assert max(gaps) == pytest.approx(0.005, abs=1e-12)
    jaw_x = np.array(jaw_x)
    assert jaw_x[:, 0].max() > twin.limits["hi"][jaw] and jaw_x[:, 1].min() < twin.limits["lo"][pitch], \
        "the test no longer reaches the limits"


@pytest.mark.parametrize("target", [5.0, -5.0])
def test_backlash_never_commands_past_the_joint_range(model, target):
    twin = make_twin(model)
    twin.set_backlash(0.004)
    i = twin.index["jaw_yaw"]
    lo, hi = twin.limits["lo"][i], twin.limits["hi"][i]
    twin.schedule(bh.SetJoint(0.0, "jaw_yaw", target))
    before, after = [], []
    for _ in range(150):
        twin.step()
        before.append(twin._play_x[i])
        after.append(twin.data.ctrl[twin._act][i])
    # The feed-forward takes the setpoint past the range during the fast move ...
    assert max(before) - 0.002 > hi if target > 0 else min(before) + 0.002 < lo, "the test no longer reaches the limit"
    # ... but what the servo tracks stays inside it.
    assert max(after) <= hi and min(after) >= lo


@pytest.mark.parametrize("value, match", [
    (-0.001, "finite and >= 0 rad, got -0.001$"),
    (math.nan, "finite and >= 0"),
    (math.inf, "finite and >= 0"),
    ([0.001, 0.002], "one value or 32"),
    ("wide", "a number or 32 numbers"),
])
def test_bad_backlash_raises_one_line(model, value, match):
    twin = make_twin(model)
    with pytest.raises(ValueError, match=match) as error:
        twin.set_backlash(value)
    assert "\n" not in str(error.value)
    per_actuator = np.zeros(len(twin.names))
    per_actuator[twin.index["jaw_pitch"]] = -1.0
    with pytest.raises(ValueError, match="for jaw_pitch"):
        twin.set_backlash(per_actuator)


def test_physics_presets_and_the_model_files_default(model):
    from twin.physics import PRESETS, configure, integrator_name

    step, integrator = PRESETS["accurate"]
    assert model.opt.timestep == pytest.approx(step) and integrator_name(model) == integrator.lower()
    fast = Twin.create(model=model, physics="fast")
    assert fast.model.opt.timestep == 0.005 and fast.substeps == 2
    assert model.opt.timestep == pytest.approx(step)  # the given model is not changed
    with pytest.raises(ValueError, match="unknown physics preset 'quick'; known: accurate, fast"):
        configure(copy.copy(model), "quick")
    with pytest.raises(ValueError, match=r"physics step must be in \[1e-5, 0.01\] s, got 1.0"):
        configure(copy.copy(model), (1.0, "RK4"))
