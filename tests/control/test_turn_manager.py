import numpy as np
import pytest

from control.interview.problem import PAUSE_MAX_S
from control.learners.turn_manager import RULES, TurnManager, TurnManagerConfig
from dialogue.turns import ACTION_HIGH, ACTION_LOW

CFG = TurnManagerConfig()
NEUTRAL = np.array([12.0, 5.0, 0.5, 0.4, 1.0])  # dwell 6.2 s: inside both dwell rules


def obs(n=1, pause_s=0.2):
    x = np.full((n, 20), 0.5)
    x[:, 1] = pause_s / PAUSE_MAX_S  # 0.2 s: floor 2.3 s, below the box's 3 s
    return x


def actions(n=1, **changes):
    a = np.tile(NEUTRAL, (n, 1))
    for column, value in changes.items():
        a[:, ("latency", "wait", "rate", "tol", "gain").index(column)] = value
    return a


def fired(tm):
    return {rule: bool(tm.last[rule][0]) for rule in RULES}


def test_neutral_action_passes_unchanged():
    tm = TurnManager()
    out = tm.adjust(actions(), obs(), np.zeros(1), {"interrupted": np.zeros(1, bool), "overlap_s": np.zeros(1)})
    assert np.allclose(out, NEUTRAL)
    assert not any(fired(tm).values())


def test_min_dwell_floor_grows_with_pause():
    tm = TurnManager()
    out = tm.adjust(actions(wait=3.0), obs(pause_s=1.0))
    assert out[0, 1] == pytest.approx(CFG.floor_base_s + CFG.floor_per_pause * 1.0)  # 5.5 s
    assert fired(tm)["min_dwell"] and tm.counts["min_dwell"][0] == 1
    out = tm.adjust(actions(wait=8.0), obs(pause_s=1.0))
    assert out[0, 1] == 8.0 and not fired(tm)["min_dwell"]
    floors = tm.floor_s(np.vstack([obs(pause_s=p) for p in (0.2, 0.6, 1.0, 2.0)]))
    assert np.all(np.diff(floors) >= 0) and floors[2] > floors[1]
    assert floors[0] == ACTION_LOW[1] and floors[-1] == ACTION_HIGH[1]


def test_min_dwell_assumes_slow_pauser_without_audio():
    x = obs(pause_s=0.2)
    x[0, [0, 1, 2, 6]] = 0.0
    tm = TurnManager()
    out = tm.adjust(actions(wait=3.0), x)
    assert out[0, 1] == pytest.approx(CFG.floor_base_s + CFG.floor_per_pause * CFG.unknown_pause_s)


def test_max_dwell_cap_takes_wait_then_latency():
    tm = TurnManager()
    out = tm.adjust(actions(wait=9.0, latency=24.0), obs())
    assert out[0, 1] + out[0, 0] / 10 == pytest.approx(CFG.max_dwell_s)
    assert out[0, 0] == 24.0 and out[0, 1] == pytest.approx(7.6)
    assert fired(tm)["max_dwell"]
    # A 2 s pauser's floor is the box's 9 s: then the latency gives way.
    out = tm.adjust(actions(wait=9.0, latency=24.0), obs(pause_s=2.0))
    assert out[0, 1] == 9.0 and out[0, 0] == pytest.approx(10.0)
    tm.adjust(actions(wait=8.0, latency=20.0), obs())
    assert not fired(tm)["max_dwell"]


def test_backchannel_injection_only_when_uncertain():
    tm = TurnManager()
    thr, ramp = CFG.uncertainty_threshold, CFG.uncertainty_ramp
    out = tm.adjust(actions(3, rate=0.45), obs(3), np.array([thr - 0.1, thr + ramp / 2, thr + 2 * ramp]))
    assert out[0, 2] == pytest.approx(0.45)
    assert out[1, 2] == pytest.approx(0.45 + 0.5 * (CFG.listening_rate - 0.45))
    assert out[2, 2] == pytest.approx(CFG.listening_rate)
    assert tm.last["backchannel"].tolist() == [False, True, True]
    out = tm.adjust(actions(3, rate=0.8), obs(3), np.ones(3))  # already above the listening level
    assert np.allclose(out[:, 2], 0.8) and not tm.last["backchannel"].any()
    assert np.allclose(tm.adjust(actions(3, rate=0.45), obs(3), None)[:, 2], 0.45)
    assert tm.counts["backchannel"].tolist() == [0, 1, 1]


def test_overlap_regulation_decays_and_is_per_env():
    tm = TurnManager()
    tm.reset(2)
    hit = {"interrupted": np.array([True, False]), "overlap_s": np.zeros(2)}
    calm = {"interrupted": np.zeros(2, bool), "overlap_s": np.zeros(2)}
    tols = [tm.adjust(actions(2), obs(2), None, hit)[:, 3]]
    for _ in range(CFG.overlap_steps):
        tols.append(tm.adjust(actions(2), obs(2), None, calm)[:, 3])
    step, decay = CFG.overlap_step, CFG.overlap_decay
    expected = [0.4 - step * decay ** k for k in range(CFG.overlap_steps)] + [0.4]
    assert np.allclose([t[0] for t in tols], expected)
    assert np.allclose([t[1] for t in tols], 0.4)  # env 1 never affected
    assert tm.counts["overlap"].tolist() == [CFG.overlap_steps, 0]


def test_overlap_alone_repeated_events_and_reset():
    tm = TurnManager()
    tm.reset(2)
    event = {"interrupted": np.zeros(2, bool), "overlap_s": np.array([0.0, 0.4])}
    tm.adjust(actions(2), obs(2), None, event)
    out = tm.adjust(actions(2), obs(2), None, event)  # second event: adds up, capped
    expected = min(CFG.overlap_step * CFG.overlap_decay + CFG.overlap_step, CFG.overlap_max)
    assert out[1, 3] == pytest.approx(0.4 - expected) and out[0, 3] == pytest.approx(0.4)
    tm.reset(2, envs=np.array([False, True]))
    assert tm.counts["overlap"][1] == 0 and np.all(tm.tolerance_penalty() == 0)
    assert tm.adjust(actions(2), obs(2))[1, 3] == pytest.approx(0.4)
    tm.adjust(actions(2), obs(2), None, event)
    tm.reset(2)
    assert all(np.all(c == 0) for c in tm.counts.values())
    assert tm.adjust(actions(2), obs(2))[1, 3] == pytest.approx(0.4)


def test_vector_env_info_masks_are_honoured():
    tm = TurnManager()
    info = {"interrupted": np.array([True, True]), "_interrupted": np.array([True, False])}
    out = tm.adjust(actions(2), obs(2), None, info)
    assert out[0, 3] < 0.4 and out[1, 3] == pytest.approx(0.4)


def test_single_action_and_scalar_info():
    tm = TurnManager()
    out = tm.adjust(NEUTRAL.astype(np.float32), obs()[0], 0.0, {"interrupted": True, "overlap_s": 0.3})
    assert out.shape == (5,) and out.dtype == np.float32
    assert out[3] == pytest.approx(0.4 - CFG.overlap_step)


def test_output_always_in_bounds():
    rng = np.random.default_rng(0)
    n = 500
    a = ACTION_LOW + rng.uniform(-0.5, 1.5, (n, 5)) * (ACTION_HIGH - ACTION_LOW)
    x = rng.uniform(0, 1, (n, 20))
    tm = TurnManager()
    for _ in range(4):
        info = {"interrupted": rng.random(n) < 0.3, "overlap_s": rng.uniform(0, 0.6, n)}
        out = tm.adjust(a, x, rng.uniform(0, 1, n), info)
        assert np.all(out >= ACTION_LOW) and np.all(out <= ACTION_HIGH)
        assert np.all(out[:, 1] >= tm.floor_s(x) - 1e-9)
        assert np.all(out[:, 1] + out[:, 0] / 10 <= CFG.max_dwell_s + 1e-9)


def test_disabled_is_identity():
    tm = TurnManager(enabled=False)
    a = actions(2, wait=3.0, latency=30.0)  # even outside the box
    out = tm.adjust(a, obs(2, pause_s=2.0), np.ones(2), {"interrupted": np.ones(2, bool)})
    assert np.array_equal(out, a) and out is not a
    assert tm.counts == {}


def test_bad_inputs():
    tm = TurnManager()
    a = actions(2)
    a[1, 1] = np.nan
    with pytest.raises(ValueError, match="max_wait_s"):
        tm.adjust(a, obs(2))
    with pytest.raises(ValueError, match="max_wait_s"):
        TurnManager(enabled=False).adjust(a, obs(2))
    with pytest.raises(ValueError, match="shape"):
        tm.adjust(np.zeros((2, 4)), obs(2))
    with pytest.raises(ValueError, match="obs_vector"):
        tm.adjust(actions(2), obs(3))
    tm.adjust(actions(2), obs(2))
    with pytest.raises(ValueError, match="reset"):
        tm.adjust(actions(3), obs(3))
    with pytest.raises(ValueError, match="uncertainty"):
        tm.adjust(actions(2), obs(2), np.array([np.inf, 0.0]))
    with pytest.raises(ValueError, match="max_dwell_s"):
        TurnManagerConfig(max_dwell_s=8.0)
    with pytest.raises(ValueError, match="listening_rate"):
        TurnManagerConfig(listening_rate=0.95)
