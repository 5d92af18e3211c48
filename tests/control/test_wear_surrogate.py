"""The wear surrogate: fitted to closed-loop twin sessions, it predicts held-out items; the
environment reports its cost per item and can charge it in the reward."""

from __future__ import annotations

import numpy as np
import pytest

from control.batched import WEAR_PER_TYPICAL_ITEM, BatchedInterviewEnv
from control.reference import reference_action
from control.wear_surrogate import collect, fit


def test_surrogate_fits_twin_sessions_and_predicts_held_out_ones():
    result = fit(collect(3, seed=5), heldout_sessions=1)
    assert result["heldout_r2"] > 0.8 and result["heldout_relative_rms"] < 0.2
    assert result["coefficients"]["duration_s"] > 0


def test_env_reports_wear_and_charges_it_when_asked():
    plain, charged = BatchedInterviewEnv(16), BatchedInterviewEnv(16, hardware_weight=0.5)
    o1, _ = plain.reset(seed=3)
    o2, _ = charged.reset(seed=3)
    _, r1, _, _, i1 = plain.step(reference_action(o1))
    _, r2, _, _, i2 = charged.step(reference_action(o2))
    assert np.all(i1["wear_cost"] > 0)
    np.testing.assert_allclose(r1 - r2, 0.5 * i1["wear_cost"] / WEAR_PER_TYPICAL_ITEM)
    with pytest.raises(ValueError, match="hardware_weight"):
        BatchedInterviewEnv(2, hardware_weight=-1.0)
