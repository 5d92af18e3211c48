"""Hard limits whatever is commanded: the recorded failures, the braking guard, and the fuzz."""

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from twin import behaviours as bh
from twin import fuzz
from twin.runtime import Twin, default_model_path
from twin.trajectory import JointGroup, _advance, _brake_segments, stopping_distance


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(default_model_path()))


def run_checked(model, commands, seconds):
    twin = Twin.create(model=model, seed=0, log_hz=None, physics="accurate")
    for command in commands:
        twin.schedule(command)
    result = fuzz.check_stream(twin, [], seconds)
    assert fuzz.violations(result) == [], result
    return twin


def test_two_gaze_commands_keep_the_eye_references_in_the_soft_range(model):
    # Recorded: the second target pushed the eye reference 0.83 deg out of the soft range.
    run_checked(model, [bh.GazeAt(0.0, (1.0, 2.0, 0.3)), bh.GazeAt(1.0, (1.0, -2.0, 2.3))], 3.0)


def test_a_gaze_target_jumping_a_metre_every_tick_stays_inside(model):
    rng = np.random.default_rng(0)
    points = rng.uniform(-1.0, 1.0, (200, 3)) + (1.0, 0.0, 1.2)
    run_checked(model, [bh.GazeAt(0.01 * k, tuple(map(float, p))) for k, p in enumerate(points)], 3.0)


def test_speech_with_the_neck_slammed_end_to_end_stays_inside(model):
    commands = [bh.Speak(0.0, 3.0, 6.0)]
    for k in range(6):
        sign = (-1.0) ** k
        commands += [bh.SetJoint(0.5 * k, "neck_yaw", 5.0 * sign), bh.SetJoint(0.5 * k, "neck_upper_pitch", 5.0 * sign),
                     bh.SetJoint(0.5 * k, "neck_lower_pitch", -5.0 * sign)]
    run_checked(model, commands, 3.5)


@settings(max_examples=200, deadline=None)
@given(v=st.floats(1e-3, 12.0), a=st.floats(-300.0, 300.0))
def test_stopping_distance_matches_the_braking_profile_it_describes(v, a):
    amax, jmax = 300.0, 3e4
    segments = _brake_segments(v, a, amax, jmax)
    x, v_end, a_end = _advance(v, a, segments, sum(d for d, _ in segments))
    assert x == pytest.approx(stopping_distance(v, a, amax, jmax), rel=1e-9, abs=1e-12)
    # Along the profile: the limits hold and the velocity never reverses before the end.
    t = np.linspace(0.0, sum(d for d, _ in segments), 50)
    for tk in t:
        _, vk, ak = _advance(v, a, segments, float(tk))
        assert abs(ak) <= amax * (1 + 1e-9) + 1e-9 or abs(ak) <= abs(a) + 1e-9
        assert vk >= -1e-6


def test_a_joint_at_rest_with_an_acceleration_has_a_stopping_distance():
    assert stopping_distance(0.0, -5.0, 300.0, 3e4) == stopping_distance(0.0, 5.0, 300.0, 3e4) > 0


def test_the_brake_override_keeps_every_limit_and_moves_no_other_joint_on():
    # Recorded in review: the override zeroed ruckig's target velocities but not the group's,
    # and a joint stopping by releasing its deceleration ended the tick at a = 0 (jerk 10x over).
    n = 2

    def neck_like():  # the neck's limits: 2 rad/s, 10 rad/s^2, 100 rad/s^3
        return JointGroup("neck", range(n), 0.01, np.full(n, 2.0), np.full(n, 10.0), np.full(n, 100.0),
                          np.full(n, -1.0), np.full(n, 1.0), np.zeros(n), np.full(n, -1.1), np.full(n, 1.1))

    group = neck_like()
    group.set_target([0.5, 0.2], [0.0, 0.5])
    group._unsafe[0] = True
    prev = [list(group._inp.current_position), [0.01, 0.0], [-10.0, 0.0]]
    group._inp.current_velocity, group._inp.current_acceleration = prev[1], prev[2]
    new = group._braked([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    assert abs(new[2][0] - prev[2][0]) <= 100.0 * 0.01 * (1 + 1e-9)  # jerk-limited over the tick
    assert new[1][0] < 0.01
    group = neck_like()
    group.set_target([0.5, 0.2], [0.0, 0.5])
    real = group._unstoppable
    forced = iter([True])

    def once(new):  # force one override of joint 0 on the first sample
        if next(forced, False):
            group._unsafe[0] = True
            return True
        return real(new)

    group._unstoppable = once
    velocities, accelerations = [], []
    for _ in range(200):
        group.update()
        velocities.append(group.velocity.copy())
        accelerations.append(group.acceleration.copy())
        assert np.all(np.abs(group.position) <= 1.0 + 1e-9)
    dv = np.abs(np.diff(np.array(velocities), axis=0)) / 0.01
    assert np.all(dv <= 10.0 * 1.01)  # no velocity jumps beyond the acceleration limit
    assert group.braked == 1 and np.all(group.target_velocity == 0.0)


def test_a_plan_that_cuts_its_brake_short_is_overridden():
    # Recorded in fuzzing: braking at the acceleration limit, re-targeted to move back; ruckig's
    # plan braked less than the limit allows and the reference left the range by 0.25 deg.
    n = 4
    group = JointGroup("eye", range(n), 0.01, np.full(n, 10.0), np.full(n, 300.0), np.full(n, 3e4),
                       np.full(n, -0.576), np.full(n, 0.576), np.zeros(n), np.full(n, -0.6), np.full(n, 0.6))
    group.state[:, 0] = (-0.50306148, -6.55843807, 300.0)
    group._snap(group.position.copy(), group.velocity.copy())
    group.state[2, 0] = 300.0
    group._inp.current_acceleration = group.acceleration.tolist()
    targets = [(-0.5236663, 4.6565806), (-0.4888955, 4.0663)]
    for position, velocity in targets * 3:
        group.set_target([position, 0, 0, 0], [velocity, 0, 0, 0])
        group.update()
        assert group.position[0] >= -0.576 - 1e-9
        q, v, a = group.state[:, 0]
        stop = q + math.copysign(stopping_distance(v, a, 300.0, 3e4), v or a)
        assert -0.576 - 1e-9 <= stop <= 0.576 + 1e-9  # still stoppable inside the range
    for _ in range(50):
        group.update()
        assert -0.576 - 1e-9 <= group.position[0] <= 0.576 + 1e-9


def test_random_streams_of_every_pattern_break_no_limit():
    # A smaller run of the slow fuzz below (the README reports the long one).
    report = fuzz.fuzz(48, seed=1)
    assert report["failing_streams"] == []
    assert report["rejected_commands"] > 0  # the streams did carry bad values


@pytest.mark.slow
def test_ten_thousand_random_streams_break_no_limit():
    report = fuzz.fuzz(10_000, seed=0, jobs=2)
    assert report["streams"] == 10_000
    assert report["failing_streams"] == [], report["failing_streams"][:10]
    assert math.isfinite(report["worst_joint_excess_deg"])


@pytest.mark.parametrize("stream", [2354, 4901, 7659])
def test_streams_the_long_fuzz_once_failed(model, stream):
    # Seed 0 of the 10 000-stream run: two plans ending on a range end overshot it by 3e-9 rad
    # (now held on the end), and one first tick from rest ran 0.12 % over the jerk limit.
    rng = np.random.default_rng([0, stream])
    twin = Twin.create(model=model, seed=stream, log_hz=None, physics="accurate")
    result = fuzz.check_stream(twin, fuzz.random_stream(rng, twin.names))
    assert fuzz.violations(result) == [], result
