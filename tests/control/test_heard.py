"""Speech perceived in the loop: under the rendered conditions the batched interview hears each
answer from its espeak-ng voicing (``control.interview.heard``)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from control.interview.batched import BatchedInterviewEnv
from control.interview.reference import reactive_reference_action
from control.interview.spaces import MODALITIES

needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None,
                                  reason="espeak-ng is not installed: the answers cannot be voiced")
AUDIO = list(MODALITIES).index("audio")


def _play(hear, n=4, steps=3, seed=3, policy=reactive_reference_action):
    env = BatchedInterviewEnv(n, observation="dict", split="heldout")
    env.core.hear = hear
    obs, _ = env.reset(seed=seed)
    seen = [obs]
    for _ in range(steps):
        obs, *_ = env.step(policy(obs))
        seen.append(obs)
    return env, seen


@needs_espeak
def test_one_answer_is_heard_where_it_was_spoken():
    from control.interview.heard import Hearer

    h = Hearer("train")
    units = h._unit_audio(2000, 1, 2, h.voice(3, 4.0))
    assert len(units) == 2 and all(u.size > 1000 for u in units)
    r = h.hear(np.random.default_rng(0), units, np.array([5.0, 7.0]), 0.8, np.array([0.9]))
    assert abs(r["onset"] - 0.8) < 0.08 and abs(r["mean_pause"] - 0.9) < 0.1
    assert 0.0 < r["kappa"] <= 1.0 and 2.0 < r["rate"] < 8.0
    assert r["speech"][:2, 3].tolist() == [1.0, 1.0] and r["speech"][2:, 3].sum() == 0
    noisy = Hearer("train", snr_db=0.0).hear(np.random.default_rng(0), units, np.array([5.0, 7.0]), 0.8,
                                             np.array([0.9]))
    assert noisy["kappa"] < r["kappa"]  # the channel knows it hears worse


@needs_espeak
def test_the_loop_hears_the_answers_and_caches_their_voicing():
    from control.interview.heard import Hearer

    hear = Hearer("train")

    def constant(obs):  # one action for both: the same turns, heard or not
        return np.tile([12.0, 6.0, 0.5, 0.4, 1.0], (len(obs["vector"]), 1))

    env, heard = _play(hear, policy=constant)
    _, model = _play(None, policy=constant)
    assert hear.answers >= 4 * 3
    for oh, om in zip(heard[1:], model[1:]):
        assert not np.array_equal(oh["speech"], om["speech"])  # the window is the signal's
        assert np.all(oh["kappa"][:, AUDIO] < 1.0) and np.all(om["kappa"][:, AUDIO] == 1.0)
        # the onset is heard close to where the patient model put it
        assert np.abs(oh["vector"][:, 0] - om["vector"][:, 0]).max() < 0.05
        for k in ("face", "pose"):
            np.testing.assert_array_equal(oh[k], om[k])  # hearing touches the audio only
    synthesised = hear.synthesised
    again, replay = _play(hear, policy=constant)  # the same answers: no new voicing, the same readings
    assert hear.synthesised == synthesised
    for a, b in zip(heard, replay):
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])


@needs_espeak
def test_the_rendered_conditions_hear_and_the_others_do_not():
    from control.interview.heard import NoiseHearer
    from control.interview.perceived import hearer

    assert hearer("B").split == "train" and hearer("B'").split == "heldout"
    assert all(hearer(c) is None for c in ("A", "B-perfect"))
    # the error model's conditions draw the audio errors the rendered ones heard
    assert all(isinstance(hearer(c), NoiseHearer) for c in ("B-noise", "B'-noise"))
    with pytest.raises(ValueError, match="unknown renderer condition"):
        hearer("C")


def test_the_audio_error_model_moves_the_features_as_heard_and_keeps_kappa_with_them():
    from control.interview.heard import NoiseHearer, fit_hearing_noise

    g = np.random.default_rng(0)
    records = []
    for k in range(200):  # a poorly heard answer (low κ) comes with a larger rate error
        kappa = g.uniform(0.1, 0.9)
        records.append((k, 0.5, 0.6, 4.0, 0.52, 0.6 * np.exp(g.normal(0, 0.1)), 4.0 * np.exp((1 - kappa) * g.normal()),
                        kappa))
    model = fit_hearing_noise(records)
    noise = NoiseHearer(model)

    class Core:
        episodes, seeds, t = np.ones(300, int), list(range(300)), np.zeros(300, int)

    ex = {"onset": np.full(300, 0.5), "mean_pause_true": np.full(300, 0.6), "rate_true": np.full(300, 4.0),
          "exchange": 0}
    out = noise(Core(), np.arange(300), ex)
    error = np.abs(np.log(out["rate"] / 4.0))
    from twin.kappa import spearman

    assert spearman(out["kappa"], error) < -0.2 and np.allclose(out["onset"], 0.52)
    with pytest.raises(ValueError, match="too few"):
        fit_hearing_noise(records[:5])


@needs_espeak
def test_a_cached_voicing_hears_exactly_as_a_fresh_one(tmp_path):
    from control.interview.heard import Hearer

    fresh, cached, again = Hearer("train", cache_dir=tmp_path), Hearer("train", cache_dir=tmp_path), Hearer("train")
    voice = fresh.voice(5, 4.2)
    a = fresh._unit_audio(2000, 1, 2, voice)  # voiced, written to the cache
    b = cached._unit_audio(2000, 1, 2, voice)  # read from it
    c = again._unit_audio(2000, 1, 2, voice)  # voiced again, no cache
    assert cached.synthesised == 0 and fresh.synthesised == again.synthesised == 2
    assert all(np.array_equal(x, y) and np.array_equal(x, z) for x, y, z in zip(a, b, c))
    assert list(tmp_path.glob("*.npz"))


@needs_espeak
def test_what_is_heard_moves_the_observation_never_the_reward():
    """The latency-alignment metric reads the patient's true onset: a perceived onset must not
    reach it (a constant policy's return is the same heard or not)."""
    from control.interview.heard import Hearer

    totals = []
    for hear in (None, Hearer("train")):
        env = BatchedInterviewEnv(4, observation="dict", split="heldout")
        env.core.hear = hear
        env.reset(seed=2)
        total = np.zeros(4)
        for _ in range(3):
            _, reward, *_ = env.step(np.tile([12.0, 6.0, 0.5, 0.4, 1.0], (4, 1)))
            total += reward
        totals.append(total)
    np.testing.assert_array_equal(*totals)
