import numpy as np
import pytest

from control.interview.problem import default_cohort
from control.interview.spaces import DICT_SHAPES, MODALITIES, NONVERBAL_FEATURES
from control.learners.counterfactual import Counterfactual, plausible_ranges
from dialogue.cohort import feature_bounds

NV = list(NONVERBAL_FEATURES)
OTHER = [i for i in range(20) if i not in NV]


@pytest.fixture(scope="module")
def cf():
    return Counterfactual()


def vectors(n=64, seed=1):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.05, 0.95, (n, 20)).astype(np.float32)
    x[:, 10:] /= x[:, 10:].sum(axis=1, keepdims=True)
    return x


def dict_obs(x, seed=2):
    n = x.shape[0]
    rng = np.random.default_rng(seed)
    obs = {k: rng.uniform(0.05, 0.6, (n, *s)).astype(np.float32) for k, s in DICT_SHAPES.items()}
    obs["vector"] = x.copy()
    obs["kappa"] = np.ones((n, 3), np.float32)
    return obs


def drop(x, obs, rows, modality):
    for r in rows:
        x[r, list(MODALITIES[modality])] = 0.0
        if obs is not None:
            obs["vector"][r, list(MODALITIES[modality])] = 0.0
            window = {"audio": "speech", "face": "face", "pose": "pose"}[modality]
            obs[window][r] = 0.0
            obs["kappa"][r, list(MODALITIES).index(modality)] = 0.0


def test_ranges_are_the_normalised_cohort_bounds(cf):
    b = feature_bounds(default_cohort(276, 0))
    low, high, _ = plausible_ranges(default_cohort(276, 0))
    assert np.allclose(cf.low, low) and np.allclose(cf.high, high)
    assert cf.low[1] == pytest.approx(b["gaze_aversion"][0])  # gaze: identity map
    assert cf.high[2] == pytest.approx((np.log10(b["head_motion_energy"][1]) + 4) / 4)
    assert cf.low[3] == pytest.approx(b["pitch_variability_st"][0] / 6)
    assert np.all((0 <= cf.low) & (cf.low < cf.high) & (cf.high <= 1))
    assert np.allclose(cf.sd, 0.5 * (cf.high - cf.low))
    assert sum(cf.au_split) == pytest.approx(1.0)


def test_changes_only_nonverbal_and_stays_plausible(cf):
    x = vectors()
    y = cf(x, np.random.default_rng(0))
    assert y.shape == x.shape and y.dtype == x.dtype
    assert np.array_equal(y[:, OTHER], x[:, OTHER])
    assert np.all(np.any(y[:, NV] != x[:, NV], axis=0))
    assert np.all(y[:, NV] >= cf.low - 1e-6) and np.all(y[:, NV] <= cf.high + 1e-6)


def test_deterministic_for_a_seed_and_pure(cf):
    x = vectors()
    before = x.copy()
    a = cf(x, np.random.default_rng(7))
    b = cf(x, np.random.default_rng(7))
    c = cf(x, np.random.default_rng(8))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.array_equal(x, before)


def test_shift_size_follows_scale():
    x = np.tile(vectors(1), (4000, 1))
    base = Counterfactual(scale=0.1)
    x[:, NV] = (base.low + base.high) / 2  # mid-range, so the clip rarely bites at scale 0.1
    d = base(x, np.random.default_rng(0))[:, NV] - x[:, NV]
    assert np.allclose(d.std(axis=0), base.sd, rtol=0.1)
    still = Counterfactual(scale=0.0)
    assert np.array_equal(still(x, np.random.default_rng(0)), x)


def test_out_of_range_observation_is_pulled_in_unless_kept():
    x = vectors(8)
    x[:, 4] = 0.9  # gaze aversion far above the cohort's 95 %
    pulled = Counterfactual(scale=0.0)(x, np.random.default_rng(0))
    kept = Counterfactual(scale=0.0, keep_observed=True)(x, np.random.default_rng(0))
    assert np.all(pulled[:, 4] < 0.9)
    assert np.array_equal(kept[:, 4], x[:, 4])


def test_dropped_modalities_untouched_vector(cf):
    x = vectors()
    drop(x, None, [0, 1], "face")
    drop(x, None, [2], "pose")
    drop(x, None, [3], "audio")
    y = cf(x, np.random.default_rng(0))
    assert np.all(y[[0, 1]][:, [3, 4, 8]] == 0)
    assert y[2, 5] == 0 and y[3, 6] == 0
    assert y[0, 5] != x[0, 5] and y[2, 3] != x[2, 3]  # the other modalities of those rows still move


def test_dict_consistent_with_vector(cf):
    x = vectors()
    obs = dict_obs(x)
    vec = cf(x, np.random.default_rng(3))
    out = cf(obs, np.random.default_rng(3))
    assert set(out) == set(DICT_SHAPES)
    assert np.array_equal(out["vector"], vec)
    assert np.array_equal(out["speech"], obs["speech"]) and np.array_equal(out["kappa"], obs["kappa"])
    d = (vec - x)[:, NV].astype(float)
    # AU12 up and AU04 down with affect (split by the cohort spreads), the gaze column with gaze,
    # each clipped into [0, 1].
    up, down = cf.au_split
    shift = np.stack([up * 2 * d[:, 0] / 5, -down * 2 * d[:, 0] / 5, d[:, 1]], axis=1)
    assert np.allclose(out["face"], np.clip(obs["face"] + shift[:, None, :], 0, 1), atol=1e-5)
    inside = np.all((obs["face"] + shift[:, None, :] > 0), axis=(1, 2))
    assert inside.sum() > 10  # most rows unclipped: the window mean moves exactly with the vector
    assert np.allclose((out["face"] - obs["face"])[inside].mean(axis=1), shift[inside], atol=1e-5)
    factor = 10 ** (2 * d[:, 2])
    assert np.allclose(out["pose"], np.clip(obs["pose"] * factor[:, None, None], 0, 1), atol=1e-5)
    for key in DICT_SHAPES:
        assert out[key].dtype == np.float32
        assert np.all((out[key] >= 0) & (out[key] <= 1))


def test_dropped_modalities_untouched_dict(cf):
    x = vectors(16)
    obs = dict_obs(x)
    drop(x, obs, [0], "face")
    drop(x, obs, [1], "pose")
    drop(x, obs, [2], "audio")
    before = {k: v.copy() for k, v in obs.items()}
    out = cf(obs, np.random.default_rng(0))
    for k in obs:
        assert np.array_equal(obs[k], before[k])  # input unchanged
    assert np.all(out["face"][0] == 0) and np.all(out["vector"][0, [3, 4, 8]] == 0)
    assert np.all(out["pose"][1] == 0) and out["vector"][1, 5] == 0
    assert np.all(out["speech"][2] == 0) and out["vector"][2, 6] == 0
    assert not np.array_equal(out["face"][1], obs["face"][1])  # a present face still moves


def test_single_observations(cf):
    x = vectors(1)
    assert cf(x[0], np.random.default_rng(0)).shape == (20,)
    obs = {k: v[0] for k, v in dict_obs(x).items()}
    out = cf(obs, np.random.default_rng(0))
    assert {k: v.shape for k, v in out.items()} == DICT_SHAPES


def test_bad_inputs(cf):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="shape"):
        cf(np.zeros((4, 19)), rng)
    bad = vectors(2)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        cf(bad, rng)
    obs = dict_obs(vectors(4))
    with pytest.raises(ValueError, match="lacks"):
        cf({k: v for k, v in obs.items() if k != "pose"}, rng)
    obs["face"] = obs["face"][:3]
    with pytest.raises(ValueError, match="batch size"):
        cf(obs, rng)
    with pytest.raises(ValueError, match="scale"):
        Counterfactual(scale=-1.0)
