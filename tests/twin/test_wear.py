"""Tests for twin.wear: counts, thermal model, life formulas, chunk independence, memory, report, input."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import rainflow

from twin.wear import ActuatorRating, WearBudget, WearLedger, write_report


def rating(name: str = "a0", **kw) -> ActuatorRating:
    base = dict(rated_torque_nm=2.0, gear_ratio=100.0, torque_constant_nm_per_a=0.02,
                winding_resistance_ohm=2.0,
                c_winding_j_per_k=2.0, c_housing_j_per_k=20.0, r_winding_housing_k_per_w=1.5,
                r_housing_ambient_k_per_w=3.0, rated_life_h=10000.0, rated_speed_rad_s=5.0)
    base.update(kw)
    return ActuatorRating(name, **base)


def feed(ledger: WearLedger, q, qd, tau, sizes=None, rng=None) -> None:
    """Feed whole arrays in one chunk (sizes None) or in random-size chunks."""
    T, i = q.shape[0], 0
    while i < T:
        k = T - i if rng is None else int(rng.integers(1, sizes + 1))
        ledger.update(q[i:i + k], qd[i:i + k], tau[i:i + k])
        i += k


def periodic(n_periods: int, N: int, fn) -> np.ndarray:
    """Whole periods sampled so that every period repeats bit-for-bit and hits its peaks exactly."""
    i = np.arange(n_periods * N + 1)
    return fn(2 * np.pi * (i % N) / N)


def flat(d, prefix=""):
    """Flatten a summary to {path: number}, for exhaustive comparisons."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flat(v, f"{prefix}{k}."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[prefix + k] = v
    return out


# 1. Sine: reversals, rainflow cycles and travel, whole chunk and irregular chunks.
@pytest.mark.parametrize("chunked", [False, True])
def test_sine_counts(chunked):
    A, At, n, N, dt = 0.5, 1.5, 5, 400, 0.01
    q = periodic(n, N, np.sin) * A
    tau = np.stack([periodic(n, N, np.cos) * At, periodic(n, N, np.sin) * At], axis=1)
    q2 = np.stack([q, q], axis=1)
    led = WearLedger([rating("cos"), rating("sin")], dt)
    rng = np.random.default_rng(1) if chunked else None
    feed(led, q2, np.gradient(q2, dt, axis=0), tau, sizes=37, rng=rng)
    s = led.summary()["actuators"]
    r = rating()
    n_of = lambda S: r.sn_cycles_ref * (r.s_ref_nm / S) ** r.sn_exponent  # noqa: E731
    for a in s.values():
        # A sine from phase 0: every peak and valley is a reversal, 2 per period; the start
        # point is not one, and the last valley is confirmed by the final quarter period.
        assert a["reversals"] == 2 * n
        assert a["travel_rad"] == pytest.approx(4 * A * n, rel=1e-12)
        # ASTM on 0, A, -A, ..., -A, 0: (2n-1) half cycles of 2A plus two half cycles of A.
        assert a["motion_cycles"] == n + 0.5
    # Torque cos from its peak: 2n half cycles of range 2A = n cycles of 2A exactly.
    assert s["cos"]["torque_cycles"] == n
    assert s["cos"]["max_torque_range_nm"] == pytest.approx(2 * At, rel=1e-12)
    assert s["cos"]["miner_damage"] == pytest.approx(n / n_of(2 * At), rel=1e-12)
    # Torque sine: n - 1/2 cycles of 2A and one cycle (two halves) of range A.
    assert s["sin"]["torque_cycles"] == n + 0.5
    assert s["sin"]["miner_damage"] == pytest.approx((n - 0.5) / n_of(2 * At) + 1 / n_of(At), rel=1e-12)


def test_dither_below_deadband_is_ignored():
    rng = np.random.default_rng(2)
    T = 5000
    q = 0.3 + rng.uniform(-4e-4, 4e-4, size=(T, 1))  # span < 1e-3 rad deadband
    tau = 1.0 + rng.uniform(-0.009, 0.009, size=(T, 1))  # span < 0.01 * 2 Nm
    led = WearLedger([rating()], 0.002)
    feed(led, q, np.zeros_like(q), tau, sizes=20, rng=rng)
    a = led.summary()["actuators"]["a0"]
    assert a["reversals"] == 0 and a["motion_cycles"] == 0 and a["torque_cycles"] == 0
    assert a["miner_damage"] == 0


def reference_turning_points(x: np.ndarray, h: float) -> list[float]:
    """Plain sequential hysteresis (the specification): idle until |x - x0| > h, then a turning
    point each time the signal retreats more than h from its running extreme."""
    d, ext, pts = 0, x[0], []
    for v in x[1:]:
        if d == 0:
            if abs(v - ext) > h:
                d, ext = (1 if v > ext else -1), v
        elif (v - ext) * d > 0:
            ext = v
        elif (ext - v) * d > h:
            pts.append(ext)
            d, ext = -d, v
    return pts


def test_reversals_match_sequential_reference():
    rng = np.random.default_rng(3)
    T, h = 4000, 1e-3
    base = np.cumsum(rng.normal(0, 4e-4, size=(T, 4)), axis=0)
    base[:, 3] = rng.uniform(-h, h, T) * 0.6  # dithering, then a real move at the end
    base[-300:, 3] += np.linspace(0, 0.05, 300)
    led = WearLedger([rating(f"a{i}") for i in range(4)], 0.01, angle_deadband_rad=h)
    feed(led, base, np.zeros_like(base), np.zeros_like(base), sizes=23, rng=rng)
    s = led.summary()["actuators"]
    for i in range(4):
        assert s[f"a{i}"]["reversals"] == len(reference_turning_points(base[:, i], h))


def test_zero_deadband_matches_batch_rainflow():
    rng = np.random.default_rng(4)
    T = 3000
    tau = np.cumsum(rng.normal(size=(T, 3)), axis=0) * 0.05
    q = np.cumsum(rng.normal(size=(T, 3)), axis=0) * 0.01
    led = WearLedger([rating(f"a{i}") for i in range(3)], 0.002, angle_deadband_rad=0, torque_deadband_frac=0)
    feed(led, q, np.zeros_like(q), tau, sizes=60, rng=rng)
    s, r = led.summary()["actuators"], rating()
    for i in range(3):
        cyc = list(rainflow.extract_cycles(tau[:, i]))
        damage = sum(c * (rg / r.s_ref_nm) ** r.sn_exponent / r.sn_cycles_ref for rg, _, c, _, _ in cyc)
        assert s[f"a{i}"]["torque_cycles"] == sum(c[2] for c in cyc)
        assert s[f"a{i}"]["miner_damage"] == pytest.approx(damage, rel=1e-12)
        assert s[f"a{i}"]["motion_cycles"] == sum(c for _, c in rainflow.count_cycles(q[:, i]))


# 2. Thermal step response against the analytic two-node solution.
def test_thermal_step_response_analytic():
    r = rating(c_winding_j_per_k=2.0, c_housing_j_per_k=20.0, r_winding_housing_k_per_w=1.5,
               r_housing_ambient_k_per_w=3.0, derate_c=50.0, limit_c=80.0)
    dt, T, tau0 = 0.1, 30000, 4.0
    led = WearLedger([r], dt, keep_history=True)
    ones = np.ones((T, 1))
    feed(led, 0 * ones, 0 * ones, tau0 * ones, sizes=50, rng=np.random.default_rng(5))
    P = (tau0 / (r.gear_ratio * r.torque_constant_nm_per_a)) ** 2 * r.winding_resistance_ohm
    cw, ch = r.c_winding_j_per_k, r.c_housing_j_per_k
    rwh, rha = r.r_winding_housing_k_per_w, r.r_housing_ambient_k_per_w
    A = np.array([[-1 / (cw * rwh), 1 / (cw * rwh)], [1 / (ch * rwh), -(1 / rwh + 1 / rha) / ch]])
    x_ss = np.array([P * (rwh + rha), P * rha])
    mu, V = np.linalg.eig(A)
    coef = np.linalg.solve(V, -x_ss)  # x(t) = x_ss + V exp(mu t) coef, x(0) = 0
    tw = led.history()["winding_c"][:, 0]
    for t in (0.1, 1.0, 5.0, 30.0, 120.0, 600.0):
        k = round(t / dt)
        exact = (x_ss + V @ (np.exp(mu * t) * coef))[0]
        assert tw[k - 1] - r.ambient_c == pytest.approx(exact, rel=1e-6)
    a = led.summary()["actuators"]["a0"]
    assert a["winding_c"] == pytest.approx(r.ambient_c + P * (rwh + rha), rel=1e-9)
    assert a["housing_c"] == pytest.approx(r.ambient_c + P * rha, rel=1e-9)
    assert a["peak_winding_c"] == pytest.approx(a["winding_c"], rel=1e-12)
    first_hot = np.argmax(tw > r.derate_c)  # 61 °C steady state crosses the 50 °C derating
    assert a["time_above_derate_s"] == pytest.approx((T - first_hot) * dt)
    assert a["time_above_limit_s"] == 0
    assert "winding_above_derate" in a["flags"] and "winding_above_limit" not in a["flags"]


# 3. Miner damage by hand; bearing consumption by hand.
def test_miner_damage_by_hand():
    r = rating(sn_exponent=4.0, sn_cycles_ref=1e6, sn_range_ref_nm=3.0)
    N, amp = 250, 1.2
    tau = amp * np.cos(np.pi * np.arange(2 * N + 1))[:, None]  # +a, -a, ... : N cycles of range 2a
    led = WearLedger([r], 0.01)
    feed(led, np.zeros_like(tau), np.zeros_like(tau), tau, sizes=7, rng=np.random.default_rng(6))
    a = led.summary()["actuators"]["a0"]
    assert a["torque_cycles"] == N
    assert a["miner_damage"] == pytest.approx(N / (1e6 * (3.0 / (2 * amp)) ** 4), rel=1e-12)


def test_bearing_consumption_by_hand():
    r = rating(rated_life_h=500.0, rated_speed_rad_s=4.0, rated_torque_nm=2.0)
    dt, T, w, t0 = 0.01, 36000, 1.5, 0.8
    t = np.arange(T)[:, None] * dt
    led = WearLedger([r], dt)
    feed(led, w * t, np.full((T, 1), w), np.full((T, 1), t0), sizes=50, rng=np.random.default_rng(7))
    a = led.summary()["actuators"]["a0"]
    consumed = w * t0 ** 3 * T * dt / (4.0 * 2.0 ** 3 * 500.0 * 3600.0)
    assert a["bearing_consumed"] == pytest.approx(consumed, rel=1e-12)
    assert a["miner_damage"] == 0 and a["torque_cycles"] == 0  # constant torque: no cycles
    hours = T * dt / 3600
    assert a["per_hour"]["bearing_consumed"] == pytest.approx(consumed / hours, rel=1e-12)
    assert a["service_interval_h"] == pytest.approx(hours / consumed, rel=1e-12)
    assert a["travel_rad"] == pytest.approx(w * (T - 1) * dt, rel=1e-9)
    assert a["reversals"] == 0


# 4. RMS torque of known signals.
def test_rms_torque():
    T = 4000
    step = np.where(np.arange(T) < T // 2, 3.0, -1.0)
    sine = 2.5 * np.sin(2 * np.pi * np.arange(T) / 400)
    tau = np.stack([step, sine], axis=1)
    led = WearLedger([rating("step"), rating("sine")], 0.002)
    feed(led, np.zeros_like(tau), np.zeros_like(tau), tau, sizes=33, rng=np.random.default_rng(8))
    s = led.summary()["actuators"]
    assert s["step"]["rms_torque_nm"] == pytest.approx(math.sqrt(5.0), rel=1e-12)
    assert s["step"]["rms_torque_ratio"] == pytest.approx(math.sqrt(5.0) / 2.0, rel=1e-12)
    assert "rms_over_rating" in s["step"]["flags"]
    assert s["sine"]["rms_torque_nm"] == pytest.approx(2.5 / math.sqrt(2), rel=1e-12)
    assert "rms_over_rating" not in s["sine"]["flags"]


# 5. Every accumulated figure is chunk independent.
def signals(T: int, n: int, seed: int, dt: float):
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None] * dt
    f = rng.uniform(0.05, 2.0, size=(3, n))
    q = sum(rng.uniform(0.02, 0.4, n) * np.sin(2 * np.pi * f[j] * t + rng.uniform(0, 6, n)) for j in range(3))
    q = q + rng.normal(0, 3e-4, size=(T, n))
    tau = 3.0 * np.sin(2 * np.pi * f[0] * 1.7 * t) + rng.normal(0, 0.05, size=(T, n)) + np.cumsum(
        rng.normal(0, 0.02, size=(T, n)), axis=0)
    q[:, 0], tau[:, 0] = 0.1, 0.5  # one static actuator
    return q, np.gradient(q, dt, axis=0), tau


def test_chunk_independence():
    dt, T, n = 0.002, 20000, 6
    q, qd, tau = signals(T, n, 9, dt)
    ratings = [rating(f"a{i}") for i in range(n)]
    whole = WearLedger(ratings, dt)
    whole.update(q, qd, tau)
    rng = np.random.default_rng(10)
    parts = WearLedger(ratings, dt)
    feed(parts, q[:T // 2], qd[:T // 2], tau[:T // 2], sizes=80, rng=rng)
    mid = parts.summary()
    assert parts.summary() == mid  # summary does not mutate the state
    feed(parts, q[T // 2:], qd[T // 2:], tau[T // 2:], sizes=80, rng=rng)
    a, b = flat(whole.summary()), flat(parts.summary())
    assert a.keys() == b.keys()
    for k in a:
        assert b[k] == pytest.approx(a[k], rel=1e-9, abs=1e-12), k
    assert whole._closed_count == parts._closed_count  # closed rainflow counts bit-identical
    assert whole._residue == parts._residue
    assert a["actuators.a1.reversals"] > 10 and a["actuators.a1.torque_cycles"] > 10
    assert a["actuators.a1.peak_winding_c"] > 25


# 6. Memory stays flat.
def test_memory_flat():
    n, dt, chunk, T = 32, 0.01, 50, 360_000  # 1 h at 100 Hz
    led = WearLedger([rating(f"a{i:02d}") for i in range(n)], dt)
    rng = np.random.default_rng(11)
    f = rng.uniform(0.05, 0.3, size=(2, n))  # head motion: a few seconds per gesture
    ph = rng.uniform(0, 6, size=(2, n))
    t0 = np.arange(chunk)[:, None] * dt
    marks = {}
    for k in range(T // chunk):
        t = k * chunk * dt + t0
        q = 0.3 * np.sin(2 * np.pi * f[0] * t + ph[0]) + 0.1 * np.sin(2 * np.pi * f[1] * t)
        q += rng.normal(0, 2e-4, q.shape)
        tau = np.sin(2 * np.pi * f[1] * t + ph[1]) + 0.3 * np.sin(2 * np.pi * 2.3 * f[0] * t)
        # Two actuators repeat a 2 s nod bit-for-bit: a steady oscillation must not grow the
        # residue (ASTM's start-point half cycles are final, not residue).
        nod = np.sin(2 * np.pi * ((k * chunk + np.arange(chunk)) % 200) / 200)
        q[:, :2], tau[:, :2] = 0.2 * nod[:, None], 1.5 * nod[:, None]
        led.update(q, np.cos(2 * np.pi * f[0] * t), tau)
        if k + 1 in (T // chunk // 10, T // chunk):
            marks[k + 1] = led.nbytes()
    early, late = marks.values()
    assert led.elapsed_s == pytest.approx(3600.0)
    assert late < 128 * 1024
    # No linear growth: 10x the samples, and the difference stays within the batching queues
    # (16 points per column); keeping one point per cycle would add about 1.3 MB here.
    assert late - early < 16 * 1024


def test_history_only_when_asked():
    led = WearLedger([rating()], 0.01)
    with pytest.raises(ValueError, match="keep_history"):
        led.history()
    kept = WearLedger([rating()], 0.01, keep_history=True)
    z = np.zeros((100, 1))
    for L in (led, kept):
        L.update(z, z, z)
    assert kept.history()["tau_nm"].shape == (100, 1)
    assert kept.nbytes() >= led.nbytes() + 4 * 100 * 8


# 7. Report files.
def test_write_report(tmp_path):
    dt, T, n = 0.002, 5000, 4
    q, qd, tau = signals(T, n, 12, dt)
    tau[:, 2] *= 3  # a hot actuator
    led = WearLedger([rating(f"joint_{i}") for i in range(n)], dt)
    feed(led, q, qd, tau, sizes=50, rng=np.random.default_rng(13))
    summary = led.summary(WearBudget(service_interval_h=1000.0))
    paths = write_report(summary, tmp_path / "out")
    assert set(paths) == {"json", "md", "png"} and all(p.exists() for p in paths.values())

    def no_nan(x):
        raise AssertionError(f"non-finite constant {x} in wear.json")

    data = json.loads(paths["json"].read_text(), parse_constant=no_nan)
    assert set(data["actuators"]) == {f"joint_{i}" for i in range(n)}
    assert data["budget"]["service_interval_h"] == 1000.0
    a0 = data["actuators"]["joint_0"]  # static: consumes nothing
    assert a0["service_interval_h"] is None and a0["miner_damage"] == 0
    assert set(a0) >= {"travel_rad", "reversals", "motion_cycles", "torque_cycles", "miner_damage",
                       "rms_torque_nm", "rms_torque_ratio", "peak_winding_c", "time_above_derate_s",
                       "bearing_consumed", "per_hour",
                       "budget_share", "service_interval_h", "flags"}
    assert data["total"]["min_service_interval_h"] > 0
    assert "joint_2" in data["total"]["flagged"]
    md = paths["md"].read_text()
    rows = [line for line in md.splitlines() if line.startswith("| joint_")]
    assert len(rows) == n and "| **total** |" in md and "Assumptions" in md
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list((tmp_path / "out").glob(".*tmp"))  # atomic writes left no temporaries


def test_report_before_any_update(tmp_path):
    summary = WearLedger([rating()], 0.01).summary()
    assert summary["actuators"]["a0"]["per_hour"]["miner_damage"] is None
    paths = write_report(summary, tmp_path)
    json.loads(paths["json"].read_text(), parse_constant=lambda x: pytest.fail(x))


# 8. Bad input.
@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # inf * 0 may warn before the ValueError
def test_bad_input():
    led = WearLedger([rating("a"), rating("b")], 0.01)
    z = np.zeros((10, 2))
    with pytest.raises(ValueError, match=r"tau_nm must have shape \(T, 2\)"):
        led.update(z, z, np.zeros((10, 3)))
    with pytest.raises(ValueError, match="chunk shapes differ"):
        led.update(z, np.zeros((9, 2)), z)
    with pytest.raises(ValueError, match=r"q_rad must have shape"):
        led.update(np.zeros(10), z, z)
    bad = z.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="tau_nm contains non-finite"):
        led.update(z, z, bad)
    bad[3, 1] = np.inf
    with pytest.raises(ValueError, match="qdot_rad_s contains non-finite"):
        led.update(z, bad, z)
    with pytest.raises(ValueError, match="q_rad contains non-finite"):
        led.update(bad, z, z)
    assert led.elapsed_s == 0  # rejected chunks leave no trace
    for dt in (0.0, -0.01, float("nan")):
        with pytest.raises(ValueError, match="dt_s must be finite and > 0"):
            WearLedger([rating()], dt)
    with pytest.raises(ValueError, match="ratings is empty"):
        WearLedger([], 0.01)
    with pytest.raises(ValueError, match=r"duplicate actuator names: \['a'\]"):
        WearLedger([rating("a"), rating("b"), rating("a")], 0.01)
    with pytest.raises(ValueError, match="rated_torque_nm must be finite and > 0"):
        rating(rated_torque_nm=-1.0)
    with pytest.raises(ValueError, match="derate_c"):
        replace(rating(), derate_c=90.0)
    with pytest.raises(ValueError, match="service_interval_h"):
        WearBudget(service_interval_h=0)


# 9. Service plans per actuator (its family's budget) and the report's budget shares.
def test_an_actuators_own_budget_replaces_the_default(tmp_path):
    dt, T = 0.01, 2000
    q = periodic(10, 200, np.sin)[:T, None] * 0.2 * np.ones((1, 2))  # 3600 reversals an hour
    lean = WearBudget(reversals_per_h=100.0, motion_cycles_per_h=50.0, plan="lip")
    led = WearLedger([rating("own", budget=lean), rating("default")], dt)
    led.update(q, np.gradient(q, dt, axis=0), np.zeros_like(q))
    s = led.summary()
    own, default = s["actuators"]["own"], s["actuators"]["default"]
    hours = led.elapsed_s / 3600.0
    assert own["reversals"] == default["reversals"] > 0  # the same motion
    assert own["budget"]["plan"] == "lip" and default["budget"]["plan"] == "default"
    assert own["budget_share"]["reversals"] == pytest.approx(own["reversals"] / hours / 100.0, rel=1e-12)
    assert default["budget_share"]["reversals"] == pytest.approx(default["reversals"] / hours / 7200.0, rel=1e-12)
    # Budget-hours: the hours the plan allows for the wear so far = worst share x elapsed hours.
    for a in (own, default):
        worst = max(v for v in a["budget_share"].values())
        assert a["budget_hours_used"] == pytest.approx(worst * hours, rel=1e-12)
        assert a["worst_resource"] == max(a["budget_share"], key=a["budget_share"].get)
    assert own["budget_share"]["reversals"] > 1.0 > default["budget_share"]["reversals"]
    assert "over_budget:reversals" in own["flags"] and s["total"]["over_budget"] == ["own"]
    assert s["total"]["worst_actuator"] == "own"
    paths = write_report(s, tmp_path)
    md = paths["md"].read_text()
    assert "use per hour / budget per hour" in md and "1.0 = on budget" in md
    own_row = next(line for line in md.splitlines() if line.startswith("| own |"))
    default_row = next(line for line in md.splitlines() if line.startswith("| default |"))
    assert "**" in own_row and "**" not in default_row  # over budget is bold, on budget is not
    assert "lip (1 actuator): service interval 2000 h" in md
    json.loads(paths["json"].read_text(), parse_constant=lambda x: pytest.fail(f"non-finite {x}"))
    with pytest.raises(ValueError, match="budget must be a WearBudget"):
        rating(budget={"reversals_per_h": 1.0})
    with pytest.raises(ValueError, match="WearBudget.reversals_per_h must be finite"):
        WearBudget(reversals_per_h=float("inf"))


def test_the_side_file_gives_each_family_its_budget(tmp_path):
    import mujoco

    from twin.paths import models_dir
    from twin.specs import SpecError, load_specs

    model = mujoco.MjModel.from_xml_path(str(models_dir() / "ameca" / "scene.xml"))
    specs = load_specs(model)
    raw = json.loads((models_dir() / "ameca" / "actuators.json").read_text())
    for spec in specs:  # every family has its plan, named after it
        budget = spec.rating.budget
        assert budget is not None and budget.plan == spec.family
        assert {k: getattr(budget, k) for k in raw["families"][spec.family]["budget"]} == \
            raw["families"][spec.family]["budget"]
    plans = {s.family: s.rating.budget for s in specs}
    assert len({(b.reversals_per_h, b.motion_cycles_per_h) for b in plans.values()}) > 3  # not one default
    good = (models_dir() / "ameca" / "actuators.json").read_text()
    bad = tmp_path / "actuators.json"
    bad.write_text(good.replace('"jaw_yaw": {"family": "jaw"}',
                                '"jaw_yaw": {"family": "jaw", "budget": {"reversals_per_h": 5}}'))
    jaw_yaw = next(s for s in load_specs(model, bad) if s.name == "jaw_yaw").rating.budget
    assert jaw_yaw.reversals_per_h == 5 and jaw_yaw.motion_cycles_per_h == plans["jaw"].motion_cycles_per_h
    bad.write_text(good.replace('"jaw_yaw": {"family": "jaw"}',
                                '"jaw_yaw": {"family": "jaw", "budget": {"reversals_per_h": -5}}'))
    with pytest.raises(SpecError, match=r"jaw_yaw.budget.reversals_per_h: must be finite and > 0"):
        load_specs(model, bad)
    bad.write_text(good.replace('"jaw_yaw": {"family": "jaw"}',
                                '"jaw_yaw": {"family": "jaw", "budget": {"nods_per_h": 5}}'))
    with pytest.raises(SpecError, match=r"actuators.json: jaw_yaw.budget \(entry\): unknown keys \['nods_per_h'\]"):
        load_specs(model, bad)
