"""The wear surrogate: fitted to closed-loop twin sessions, it predicts held-out items; the
environment reports its cost per item and can reward hardware economy as an 11th metric."""

from __future__ import annotations

import numpy as np
import pytest

from control.closed_loop.session import policy_from
from control.experiments.fit_wear import collect
from control.interview.batched import WEAR_PER_TYPICAL_ITEM, BatchedInterviewEnv
from control.interview.reference import reference_action
from control.interview.wear_surrogate import FEATURES, features, fit, load


def test_surrogate_fits_twin_sessions_and_predicts_held_out_ones():
    rows = collect(3, seed=5, learned=policy_from("rule"))
    assert {r["session"] for r in rows} == {0, 1, 2}
    result = fit(rows, heldout_sessions=1)
    assert result["heldout_r2"] > 0.8 and result["heldout_relative_rms"] < 0.2
    assert result["coefficients"]["duration_s"] > 0


def test_more_or_larger_nods_never_predict_less_wear():
    coef = load()
    assert np.all(coef >= 0) and len(coef) == len(FEATURES)
    gains = np.linspace(0.85, 1.15, 7)
    for gain in gains:
        wear = features(10.0, 4.0, np.arange(6), gain) @ coef
        assert np.all(np.diff(wear) >= 0)
    for nods in range(1, 6):
        wear = features(10.0, 4.0, nods, gains) @ coef
        assert np.all(np.diff(wear) >= 0)
    # a fitted coefficient the features would turn negative is refused at load
    assert np.all(features(1.0, 1.0, 3, 0.85) >= 0)


def test_a_surrogate_file_with_a_negative_coefficient_is_refused(tmp_path):
    import json

    bad = tmp_path / "s.json"
    bad.write_text(json.dumps({"coefficients": dict(zip(FEATURES, [1e-8, 1e-9, -1e-8, 1e-8]))}))
    with pytest.raises(ValueError, match=">= 0"):
        load(bad)


def test_hardware_economy_is_the_eleventh_metric_with_its_share_of_the_preference():
    plain, off, traded = BatchedInterviewEnv(16), BatchedInterviewEnv(16, hardware_weight=0.0), \
        BatchedInterviewEnv(16, hardware_weight=0.3)
    obs = [env.reset(seed=3)[0] for env in (plain, off, traded)]
    np.testing.assert_array_equal(obs[0], obs[2])  # w_hw is not observed: the same patients and w
    (_, r0, _, _, i0), (_, r1, _, _, i1), (_, r2, _, _, i2) = (env.step(reference_action(o))
                                                                for env, o in zip((plain, off, traded), obs))
    assert np.all(i0["wear_cost"] > 0) and i0["metrics"].shape == (16, 10) and i2["metrics"].shape == (16, 11)
    economy = np.clip(1.0 - 0.5 * i0["wear_cost"] / WEAR_PER_TYPICAL_ITEM, 0.0, 1.0)
    np.testing.assert_allclose(i2["metrics"][:, 10], economy)
    np.testing.assert_allclose(i0["hardware_economy"], economy)  # reported when not rewarded too
    np.testing.assert_array_equal(r0, r1)  # weight 0: the paper's reward, bit for bit
    np.testing.assert_allclose(r2, 0.7 * r0 + 0.3 * economy)
    np.testing.assert_array_equal(i0["metrics"], i2["metrics"][:, :10])
    # A slower turn costs more wear time: the hardware metric falls.
    slow = reference_action(obs[0]).copy()
    slow[:, 0] = 24.0
    env = BatchedInterviewEnv(16, hardware_weight=0.3)
    env.reset(seed=3)
    assert env.step(slow)[4]["hardware_economy"].mean() < economy.mean()
    for bad in (-0.1, 1.0, float("nan"), "x"):
        with pytest.raises(ValueError, match="hardware_weight"):
            BatchedInterviewEnv(2, hardware_weight=bad)
