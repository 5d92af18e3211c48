"""JointGroup: ruckig pitfalls guarded, limits respected, clamps documented."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from twin.trajectory import JointGroup


def eye_group():
    n = 4
    return JointGroup("eye", range(n), 0.01, np.full(n, 10.0), np.full(n, 300.0), np.full(n, 3e4),
                      np.full(n, -0.576), np.full(n, 0.576), np.zeros(n), np.full(n, -0.6), np.full(n, 0.6))


small = st.floats(min_value=-1e-5, max_value=1e-5)


@settings(max_examples=300, deadline=None)
@given(start=st.lists(st.floats(-0.5, 0.5), min_size=4, max_size=4),
       velocity=st.lists(st.floats(-2e-3, 2e-3), min_size=4, max_size=4),
       dp=st.lists(small, min_size=4, max_size=4),
       dv=st.lists(st.floats(-3e-4, 3e-4), min_size=4, max_size=4))
def test_near_equal_retargets_never_raise(start, velocity, dp, dv):
    # The known pitfall: a state almost equal to its target with tiny velocities made ruckig raise.
    group = eye_group()
    group._snap(np.array(start), np.array(velocity))
    group.set_target(np.add(start, dp), np.add(velocity, dv))
    for _ in range(5):
        group.update()
    assert np.all(np.isfinite(group.state))


def test_targets_are_clamped_to_the_soft_range_and_non_finite_rejected():
    group = eye_group()
    assert group.set_target([2.0, -2.0, 0.1, 0.0]).tolist() == [0.576, -0.576, 0.1, 0.0]
    with pytest.raises(ValueError, match="4 finite values"):
        group.set_target([math.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="4 finite values"):
        group.set_target([0, 0, 0])
    with pytest.raises(ValueError, match="target velocity must be 4 finite values"):
        group.set_target([0, 0, 0, 0], [math.inf, 0, 0, 0])


def test_a_fast_target_near_the_range_end_is_slowed_so_the_reference_can_stop():
    group = eye_group()
    group.set_target([0.55, 0, 0, 0], [9.0, 0, 0, 0])
    # 0.026 rad from the end, 9 rad/s could not stop in time: the target speed is capped.
    assert 0 < group.target_velocity[0] < 9.0
    for _ in range(100):
        group.update()
        assert group.position[0] <= 0.6


def test_recorded_near_equal_state_that_made_ruckig_raise():
    # Seen in an 8-hour run: joint 0 is 2e-8 rad from its target with ~1e-4 rad/s velocities.
    group = eye_group()
    group._snap(np.array([-0.04672099115620171, 0.05736438526188582, 0.01715377480426736, 0.05741848006029958]),
                np.array([-0.0001099009171390275, 0.001157820729358328, -0.0001177137301289904, 0.001159317238679652]))
    group.set_target([-0.04672097202049725, 0.0572313159630802, 0.01715480774243339, 0.05728528807323253],
                     [-0.0001003769016620637, -0.003165897417328756, 0.0, -0.00316852314180549])
    group.update()
    assert np.all(np.isfinite(group.state))


def test_second_recorded_failure_is_recovered_by_a_jerk_safe_snap():
    # Seen in an 8-hour run: joint 1 is 1e-8 rad from its target, 1e-4 rad/s to shed.
    group = eye_group()
    group._snap(np.array([-0.0259616522287102, 0.0879887674128587, 0.03787825461663973, 0.0879554508749933]),
                np.array([-0.002924919753366506, 0.0001005846361867846, -0.002924288363210376, 0.0001168892017844314]))
    group.set_target([-0.02586100651012882, 0.08798875600567091, 0.03797885404503399, 0.08795489180571975],
                     [0.003049754111995179, 0.0, 0.003047746927128253, 0.0])
    before = group.state.copy()
    group.update()
    jerk = np.abs(np.diff(np.vstack([before[2], group.state[2]]), axis=0)) / 0.01
    assert np.all(jerk <= 3e4)


def test_the_recorded_jaw_command_runs(tmp_path):
    # ruckig's planner failed on this valid command (a move within 1-2 ulp of a profile
    # boundary); the plan is retried a nanoradian shorter.
    import json

    from control.cli import main

    script = tmp_path / "jaw.json"
    script.write_text(json.dumps({"duration_s": 0.5, "commands": [
        {"t": 0, "cmd": "set", "actuator": "jaw_pitch", "target_rad": 0.054000000000000006}]}))
    assert main(["twin", "run", "--script", str(script), "--out", str(tmp_path / "run")]) == 0
