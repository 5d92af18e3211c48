import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import control.interview.env  # noqa: F401  (registers AmecaInterview-v0)
from control.interview.env import ENV_ID, METRIC_NAMES, MODALITIES, N_STEPS, AmecaInterviewEnv
from control.interview.reference import best_constant_action, evaluate, reference_action
from dialogue.turns import ACTION_HIGH, ACTION_LOW

MID = ((ACTION_LOW + ACTION_HIGH) / 2).astype(np.float32)


def rollout(env, seed, policy=None, options=None):
    obs, info = env.reset(seed=seed, options=options)
    observations, rewards, infos = [obs], [], []
    done = False
    while not done:
        action = MID if policy is None else policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        done = terminated or truncated
    return np.array(observations), np.array(rewards), infos


def test_registered_and_check_env():
    env = gym.make(ENV_ID)
    check_env(env.unwrapped, skip_render_check=True)
    control.interview.env.register()  # a second registration is a no-op
    assert ENV_ID in gym.envs.registry


def test_spaces():
    env = AmecaInterviewEnv()
    assert env.observation_space.shape == (20,)
    np.testing.assert_allclose(env.action_space.low, ACTION_LOW, rtol=1e-6)
    np.testing.assert_allclose(env.action_space.high, ACTION_HIGH, rtol=1e-6)


def test_25_steps_then_terminated_with_screening():
    env = AmecaInterviewEnv()
    env.reset(seed=3)
    for t in range(N_STEPS):
        obs, _, terminated, truncated, info = env.step(MID)
        assert env.observation_space.contains(obs)
        assert terminated == (t == N_STEPS - 1) and not truncated
        assert info["item"] == (f"phq8:{t + 1}" if t < 8 else f"pclc:{t - 7}")
    assert obs[9] == pytest.approx(1.0)
    screening = info["screening"]
    assert set(screening) == {"phq8", "pclc"}
    assert screening["phq8"]["cutpoint"] == 10 and screening["pclc"]["cutpoint"] == 44
    assert screening["phq8"]["true_total"] == sum(env.patient.phq8)
    with pytest.raises(RuntimeError):
        env.step(MID)


def test_seeding_determines_the_episode():
    env = AmecaInterviewEnv()
    a = rollout(env, 11)
    b = rollout(AmecaInterviewEnv(), 11)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    c = rollout(env, 12)
    assert not np.array_equal(a[0], c[0])


def test_metrics_in_unit_interval_and_reward_is_weighted_sum():
    env = AmecaInterviewEnv()
    rng = np.random.default_rng(0)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        w = obs[10:].astype(float)
        assert w.sum() == pytest.approx(1.0, abs=1e-5)
        done = False
        while not done:
            action = ACTION_LOW + rng.random(5) * (ACTION_HIGH - ACTION_LOW)
            obs, reward, done, _, info = env.step(action)
            m = np.array([info[name] for name in METRIC_NAMES])
            assert np.all((m >= 0) & (m <= 1))
            np.testing.assert_allclose(m, info["metrics"])
            assert reward == pytest.approx(float(env.w @ m))
            for key in ("wasted_wait_s", "overlap_s", "clarification", "cut_consistency",
                        "backchannel_precision"):
                assert key in info
            assert info["clarification"] == (info["clarity"] == 0.0)


def test_fixed_and_given_preferences():
    obs, _ = AmecaInterviewEnv(preference="fixed").reset(seed=0)
    np.testing.assert_allclose(obs[10:], 0.1, rtol=1e-6)
    w = np.arange(10.0)
    obs, _ = AmecaInterviewEnv(preference=w).reset(seed=0)
    np.testing.assert_allclose(obs[10:], w / w.sum(), rtol=1e-6)
    with pytest.raises(ValueError):
        AmecaInterviewEnv(preference=-np.ones(10))


def test_heldout_split_uses_only_heldout_patients():
    env = AmecaInterviewEnv(split="heldout")
    heldout = {p.id for p in env.cohort.heldout()}
    seen = set()
    for seed in range(40):
        env.reset(seed=seed)
        assert env.patient.is_heldout()
        seen.add(env.patient.id)
    assert seen <= heldout and len(seen) > 10
    train_env = AmecaInterviewEnv()
    for seed in range(40):
        train_env.reset(seed=seed)
        assert not train_env.patient.is_heldout()
        train_env.reset(seed=seed, options={"split": "heldout"})
        assert train_env.patient.is_heldout()


def test_bad_actions():
    env = AmecaInterviewEnv()
    env.reset(seed=0)
    for bad in ([np.nan, 5, 0.5, 0.3, 1.0], [12, np.inf, 0.5, 0.3, 1.0], [1, 2, 3]):
        with pytest.raises(ValueError):
            env.step(np.array(bad, dtype=float))
    _, _, _, _, info = env.step(np.array([100, -5, 2, -1, 9], dtype=float))  # clipped, documented
    np.testing.assert_allclose(info["action"], [24, 3, 0.85, 0.0, 1.15])


def test_modality_dropout_zeroes_masked_features():
    env = AmecaInterviewEnv(modality_dropout=0.5)
    seen = {name: 0 for name in MODALITIES}
    obs, info = env.reset(seed=0)
    for _ in range(N_STEPS):
        for name, index in MODALITIES.items():
            if info["kappa"][name] == 0.0:
                seen[name] += 1
                assert np.all(obs[list(index)] == 0.0)
            else:  # audio present or not; face and pose: the share of frames the eye saw the face
                assert info["kappa"][name] == 1.0 if name == "audio" else 0.0 < info["kappa"][name] <= 1.0
        obs, _, _, _, info = env.step(MID)
    assert all(count > 0 for count in seen.values())
    obs, info = AmecaInterviewEnv(modality_dropout=1.0).reset(seed=0)
    assert all(k == 0.0 for k in info["kappa"].values())
    assert np.all(obs[[0, 1, 2, 3, 4, 5, 6, 8]] == 0.0)
    obs, info = AmecaInterviewEnv().reset(seed=0)
    assert info["kappa"]["audio"] == 1.0 and all(0.0 < k <= 1.0 for k in info["kappa"].values())


def test_long_wait_and_low_tolerance_interrupt_a_slow_pauser_less():
    env = AmecaInterviewEnv()
    slow = max(env.cohort.train(), key=lambda p: p.profile.pause_s * p.profile.units_per_answer)
    patient = {"patient_id": slow.id}
    patient_rule = np.array([14, 9.0, 0.6, 0.0, 1.0])
    hasty_rule = np.array([14, 3.0, 0.6, 0.7, 1.0])
    counts = []
    for rule in (patient_rule, hasty_rule):
        n = 0
        for seed in range(4):
            _, _, infos = rollout(env, seed, policy=lambda obs, r=rule: r, options=patient)
            n += sum(i["interrupted"] for i in infos)
        counts.append(n)
    assert counts[0] < counts[1]
    assert counts[1] >= 10  # a hasty rule really cuts this patient off


def test_reference_and_constant_search_run():
    factory = AmecaInterviewEnv
    action, score = best_constant_action(factory, n_episodes=2, seed=0, n_candidates=3, refine_rounds=1)
    assert action.shape == (5,) and np.all(action >= ACTION_LOW - 1e-6) and np.all(action <= ACTION_HIGH + 1e-6)
    assert 0 < score <= N_STEPS
    a = reference_action(AmecaInterviewEnv().reset(seed=0)[0])
    assert np.all(a >= ACTION_LOW - 1e-6) and np.all(a <= ACTION_HIGH + 1e-6)
    assert np.all(np.isfinite(reference_action(np.zeros(20, np.float32))))  # everything masked
    assert 0 < evaluate(reference_action, factory, n_episodes=2, seed=0, split="heldout") <= N_STEPS


def test_reference_beats_good_constant_actions_on_heldout_patients():
    """DESIGN.md: a state-dependent rule must beat constant actions on held-out patients by a clear
    margin. Fast, deterministic version (60 held-out episodes, common seeds); the full comparison
    (best constant searched on train, 200 held-out episodes) is ``python -m control.interview.reference``."""
    from control.interview.reference import constant, episode_returns
    from dialogue.turns import RULE_ACTION

    ref = episode_returns(reference_action, AmecaInterviewEnv, 60, seed=20_000, split="heldout")
    good = np.array([10.0, 4.25, 0.4875, 0.44, 0.98], np.float32)  # the train search's usual optimum
    for action in (MID, RULE_ACTION.to_array(), good):
        con = episode_returns(constant(action), AmecaInterviewEnv, 60, seed=20_000, split="heldout")
        diff = ref - con
        se = diff.std(ddof=1) / np.sqrt(len(diff))
        assert diff.mean() > 3 * se and diff.mean() > 0.01 * con.mean()
