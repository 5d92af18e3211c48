"""Scripts: parsing, clear errors on malformed input, and random command streams (hypothesis)."""

import json
import math

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from twin import behaviours as bh
from twin.runtime import Twin, default_model_path

NAMES = None


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(default_model_path()))


def write(tmp_path, payload, name="s.json"):
    path = tmp_path / name
    path.write_text(payload if isinstance(payload, str) else json.dumps(payload))
    return path


def test_builtin_script_by_name_and_by_path():
    by_name = bh.load_script("listening")
    by_path = bh.load_script(bh.builtin_scripts_dir() / "listening.json")
    assert by_name == by_path
    assert by_name.duration_s == 60.0
    kinds = {bh.COMMAND_NAMES[type(c)] for c in by_name.commands}
    assert {"gaze_at", "idle", "backchannel", "nod"} <= kinds


@pytest.mark.parametrize(
    "payload, message",
    [
        ("{ nope", "not valid JSON"),
        ({"commands": "x"}, "'commands' must be a list"),
        ({"commands": [{"t": 0, "cmd": "dance"}]}, r"command #0: unknown command 'dance'"),
        ({"commands": [{"t": 0, "cmd": "nod", "speed": 2}]}, r"command #0 \(nod\): unknown fields \['speed'\]"),
        ({"commands": [{"cmd": "blink"}]}, "missing start time 't'"),
        ('{"commands": [{"t": NaN, "cmd": "blink"}]}', r"command #0 \(blink\): t must be finite"),
        ({"commands": [{"t": 1, "cmd": "gaze_at", "point": [1, 2]}]}, "point must be"),
        ({"commands": [{"t": 1, "cmd": "set", "actuator": "tail", "target_rad": 0}]}, "unknown actuator 'tail'"),
        ({"commands": [{"t": 1, "cmd": "backchannel", "kinds": ["wink"]}]}, "kinds must be"),
        ({"commands": [{"t": 1, "cmd": "speak", "duration_s": -1}]}, "duration_s must be"),
        ({"commands": [], "tempo": 3}, r"unknown keys \['tempo'\]"),
    ],
)
def test_malformed_scripts_name_the_problem(tmp_path, payload, message):
    actuators = frozenset(["jaw_pitch"])
    with pytest.raises(bh.CommandError, match=message):
        bh.load_script(write(tmp_path, payload), actuators)


def test_unknown_script_name_lists_builtins():
    with pytest.raises(bh.CommandError, match="built-in scripts: gaze_shifts, listening, speaking"):
        bh.load_script("dancing")


# -- random command streams ------------------------------------------------------------------

finite_or_not = st.one_of(
    st.floats(min_value=-10, max_value=10, allow_nan=False),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e9, -1e9]),
)
times = st.floats(min_value=0.0, max_value=2.5)
JOINTS = None


def commands(joint_names):
    return st.one_of(
        st.builds(bh.GazeAt, times, st.tuples(finite_or_not, finite_or_not, finite_or_not)),
        st.builds(bh.Nod, times, finite_or_not, st.integers(-2, 25), finite_or_not),
        st.builds(bh.Backchannel, times,
                  st.lists(st.sampled_from(["nod", "smile", "brow_raise", "wink"]), max_size=3).map(tuple),
                  finite_or_not),
        st.builds(bh.Blink, times, finite_or_not),
        st.builds(bh.Speak, times, finite_or_not, finite_or_not),
        st.builds(bh.Idle, times, st.booleans()),
        st.builds(bh.SetJoint, times, st.sampled_from(joint_names + ["tail"]), finite_or_not,
                  st.one_of(st.none(), finite_or_not)),
    )


def test_random_command_streams_never_drive_a_joint_past_its_limits(model):
    twin0 = Twin.create(model=model)
    names = list(twin0.names)

    @settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(st.lists(commands(names), min_size=1, max_size=12))
    def check(stream):
        twin = Twin.create(model=model, log_hz=100.0, physics="accurate")  # the physics the limits hold for
        accepted = 0
        for command in stream:
            try:
                twin.schedule(command)
                accepted += 1
            except bh.CommandError:
                continue  # rejected with a message: the documented behaviour for bad values
        twin.run(3.0)
        log = twin.log()
        lo, hi = twin.limits["lo"], twin.limits["hi"]
        tol = math.radians(0.05)  # MuJoCo's soft joint-limit constraint may yield this little
        assert np.all(np.isfinite(log["q"]))
        assert np.all(log["q"] >= lo - tol) and np.all(log["q"] <= hi + tol)
        # References never leave the soft range (up to the planner's rounding).
        assert np.all(log["ref"] >= twin.soft_lo - 1e-9) and np.all(log["ref"] <= twin.soft_hi + 1e-9)
        lim = twin.limits
        assert np.all(np.abs(log["ref_v"]) <= lim["max_velocity"] * (1 + 1e-6))
        assert np.all(np.abs(log["ref_a"]) <= lim["max_acceleration"] * (1 + 1e-6))
        jerk = np.abs(np.diff(log["ref_a"], axis=0)) / twin.dt_tick
        assert np.all(jerk <= lim["max_jerk"] * (1 + 1e-6))

    check()


def test_runs_longer_than_a_day_are_refused_before_anything_is_written(tmp_path):
    from twin.run import run_script_to_dir

    with pytest.raises(bh.CommandError, match="duration_s must be in"):
        bh.parse_script({"duration_s": 1e308, "commands": []}, "long.json")
    with pytest.raises(bh.CommandError, match="t must be in"):
        bh.parse_script({"commands": [{"t": 1e308, "cmd": "blink"}]}, "late.json")
    script = tmp_path / "ok.json"
    script.write_text(json.dumps({"duration_s": 1.0, "commands": []}))
    with pytest.raises(ValueError, match="at most 86400"):
        run_script_to_dir(str(script), tmp_path / "run", seconds=1e308)
    assert not (tmp_path / "run").exists()  # no config.json left behind
