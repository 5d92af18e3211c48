"""Renderer conditions: the batched interview's face and pose features perceived from frames
(rendered, or drawn from the perception-error model), the read-out of a window, and the
renderer-swap command's checks."""

from __future__ import annotations

import numpy as np
import pytest

from control.experiments import renderer_swap as swap
from control.interview import perceived as pc
from control.interview.batched import BatchedInterviewEnv
from control.interview.reference import reactive_reference_action
from control.interview.spaces import MODALITIES, WINDOW

FACE, POSE = list(MODALITIES).index("face"), list(MODALITIES).index("pose")


def _readings(n=3, conf=0.9, au12=2.0, au04=0.5, head=None):
    from twin.perception import AUS

    aus = np.zeros((n, WINDOW, len(AUS)))
    aus[:, :, AUS.index("AU12")], aus[:, :, AUS.index("AU04")] = au12, au04
    pose = np.zeros((n, WINDOW, 6))
    if head is not None:
        pose[:, :, 2:5] = head
    return {"face_confidence": np.full((n, WINDOW), conf), "reliability": np.full((n, WINDOW), 0.6 * conf),
            "aus": aus, "pose": pose}


def test_a_window_read_out_gives_affect_motion_and_reliability():
    coef = [-4.0, 30.0, 10.0, 8.0, -5.0]
    still = pc.aggregate(_readings(), coef)
    assert np.allclose(still["affect"], 1.5) and np.all(still["face_found"])
    assert np.allclose(still["kappa_face"], 0.54) and np.allclose(still["kappa_pose"], 0.54)
    assert np.all(still["energy"] == 0.0)
    # a head turning 0.05 rad a frame moves at 0.2 rad/s: energy 0.04 rad^2/s^2
    ramp = np.zeros((3, WINDOW, 3))
    ramp[:, :, 0] = 0.05 * np.arange(WINDOW)
    moving = pc.aggregate(_readings(head=ramp), coef)
    assert np.allclose(moving["energy"], (0.05 / pc.FRAME_DT_S) ** 2)
    assert np.allclose(moving["pose"][:, :, 0], 0.05 / pc.FRAME_DT_S)
    # no face in any frame: the channel counts as absent, and its κ is 0
    none = pc.aggregate(_readings(conf=0.1), coef)
    assert not none["face_found"].any() and not none["pose_found"].any() and np.all(none["kappa_pose"] == 0)


def _truth(n, share, offered, speed=0.2, seed=0):
    return {"au12": np.full((n, WINDOW), 1.0), "au04": np.full((n, WINDOW), 0.3), "share": share,
            "speed": np.full((n, WINDOW, 3), speed), "offered": offered, "rest": np.zeros((n, 3)),
            "posture": np.full(n, 0.1), "frame_u": np.random.default_rng(seed).random((n, WINDOW, pc.FRAME_DRAWS))}


def test_frame_states_follow_the_truth():
    n = 64
    s = pc.frame_states(_truth(n, np.r_[np.zeros(32), np.ones(32)], np.r_[np.zeros(32), np.ones(32)]))
    assert not s["averted"][:32].any() and s["averted"][32:].all()
    assert s["look"][32:].all() and 0.4 < s["look"][:32].mean() < 0.8  # the eye leaves the face at low immediacy
    steps = np.abs(np.diff(s["pose"][:32, :, 2], axis=1))  # head yaw moves at the window's speed
    assert np.allclose(steps[steps > 0], 0.2 * pc.FRAME_DT_S)


def test_a_window_looks_away_in_one_episode_that_keeps_the_share_on_average():
    n = 4000
    s = pc.frame_states(_truth(n, np.full(n, 0.3), np.ones(n)))
    assert abs(s["averted"].mean() - 0.3) < 0.01
    runs = np.abs(np.diff(s["averted"].astype(int), axis=1)).sum(1)
    assert runs.max() <= 2  # one look-away, in one piece
    counts = s["averted"].sum(1)
    assert set(np.unique(counts)) == {2, 3}  # round(0.3 x 8) randomly rounded


def test_kappa_leaves_off_face_frames_out_and_the_look_share_is_its_own():
    r = _readings(n=2)
    r["face_confidence"][:, 4:] = 0.1  # the robot's eye off the face on half the frames
    r["reliability"][:, 4:] = 0.05
    out = pc.aggregate(r, [-4.0, 30.0, 10.0, 8.0, -5.0])
    assert np.allclose(out["kappa_face"], 0.54) and np.allclose(out["look_share"], 0.5)
    r["reliability"][0, :4] = [0.9, 0.9, 0.1, 0.1]  # one poor frame pair lowers κ_pose
    r["kappa_pose"] = r["reliability"].copy()
    out = pc.aggregate(r, [-4.0, 30.0, 10.0, 8.0, -5.0])
    assert out["kappa_pose"][0] < out["kappa_pose"][1] and np.isclose(out["kappa_face"][0], 0.5)


def test_the_jaw_follows_the_speech_and_blinks_come_at_the_patients_rate():
    from twin.perception import AUS

    n = 4000
    truth = _truth(n, np.zeros(n), np.ones(n))
    truth["pause"], truth["rate"] = np.full(n, 0.5), np.full(n, 4.0)  # a two-frame pause
    truth["blink"] = np.r_[np.full(n // 2, 10.0), np.full(n // 2, 30.0)]
    s = pc.frame_states(truth)
    jaw = s["aus"][:, :, AUS.index("AU26")]
    rest = jaw <= pc.REST_JAW_MAX
    assert np.all(rest.sum(1) >= 2) and jaw.max() <= pc.SPEECH_JAW_MAX
    # while talking, the jaw opens and closes with the syllables (4 a second sampled at 4 Hz: one
    # phase per window); across windows it covers the range
    assert jaw[~rest].std() > 0.3
    blink = s["aus"][:, :, AUS.index("AU45")] > 0
    slow, fast = blink[: n // 2].mean(), blink[n // 2:].mean()
    assert slow == pytest.approx(10 / 60 * pc.BLINK_S, rel=0.15) and fast == pytest.approx(30 / 60 * pc.BLINK_S, rel=0.1)
    # condition A's features do not read the jaw or the lids: unchanged by them
    a = pc.perceive_perfectly(truth)
    truth["blink"] = np.full(n, 20.0)
    b = pc.perceive_perfectly(truth)
    for k in ("affect", "share", "energy", "kappa_face", "kappa_pose"):
        assert np.array_equal(a[k], b[k]), k


def test_the_error_model_draws_kappa_and_error_as_rendered_pairs():
    """Fitted to windows where a low κ comes with a large error, the drawn readings keep it."""
    from twin.perception import AUS

    g = np.random.default_rng(0)
    n = 400
    states = pc.frame_states(_truth(n, np.full(n, 0.2), np.ones(n), seed=1))
    states["patient"] = np.arange(n)
    kappa = g.uniform(0.05, 1.0, (n, WINDOW))
    readings = {"face_confidence": np.where(states["look"], 0.95, 0.05), "reliability": kappa, "kappa_pose": kappa,
                "aus": states["aus"] + g.normal(size=states["aus"].shape) * (1.2 - kappa)[:, :, None],
                "pose": states["pose"].copy()}
    model = pc.PerceptionNoise.fit(states, readings, appearances=2)
    noise = pc.PerceptionNoise(model)
    fresh = pc.frame_states(_truth(n, np.full(n, 0.2), np.ones(n), seed=2))
    drawn = noise(fresh, np.arange(n), [np.random.default_rng([7, i]) for i in range(n)])
    again = noise(fresh, np.arange(n), [np.random.default_rng([7, i]) for i in range(n)])
    assert all(np.array_equal(drawn[k], again[k]) for k in drawn)
    look = fresh["look"]
    error = np.abs(drawn["aus"][:, :, AUS.index("AU12")] - fresh["aus"][:, :, AUS.index("AU12")])[look]
    from twin.kappa import spearman

    assert spearman(drawn["reliability"][look], error) < -0.2
    assert np.all(drawn["face_confidence"][~look] < 0.5)


def test_a_perfect_reader_finds_the_share_of_the_frames_it_sees():
    n = 512
    out = pc.perceive_perfectly(_truth(n, np.full(n, 0.5), np.ones(n)))
    assert np.allclose(out["share"].mean(), 0.5, atol=0.02) and np.allclose(out["affect"], 0.7)
    assert np.all(out["kappa_face"] == 1.0)


def test_b_perfect_is_condition_a():
    """A is a perfect reader of the very frames the rendered conditions show: played through the
    renderer-condition hook, a perfect reader gives A's observations and returns, bit for bit."""
    for observation in ("dict", "vector"):
        a = BatchedInterviewEnv(64, observation=observation, split="heldout")
        b = BatchedInterviewEnv(64, observation=observation, split="heldout", perception="B-perfect")
        oa, _ = a.reset(seed=11)
        ob, _ = b.reset(seed=11)
        total_a, total_b = np.zeros(64), np.zeros(64)
        for _ in range(30):  # past an episode boundary
            for key in (oa if observation == "dict" else {"vector": None}):
                va, vb = (oa[key], ob[key]) if observation == "dict" else (oa, ob)
                np.testing.assert_array_equal(va, vb)
            act = reactive_reference_action(oa) if observation == "dict" else np.tile([12.0, 6.0, 0.5, 0.4, 1.0], (64, 1))
            oa, ra, *_ = a.step(act)
            ob, rb, *_ = b.step(act)
            total_a, total_b = total_a + ra, total_b + rb
        assert np.array_equal(total_a, total_b)


def test_under_a_the_gaze_feature_carries_the_patients_response():
    """There is no clean reaction channel: A's gaze-aversion feature is the patient's total share,
    so a compensating patient looks away more after an over-immediate exchange."""
    env = BatchedInterviewEnv(2048, split="heldout")
    shares = {}
    for gain in (0.85, 1.15):
        obs, _ = env.reset(seed=3)
        for _ in range(4):
            obs, *_ = env.step(np.tile([12.0, 6.0, 0.5, 0.4, gain], (2048, 1)))
        shares[gain] = obs[:, 4]
    compensates = env.core.P["reaction_slope"] > 0.2
    reciprocates = env.core.P["reaction_slope"] < -0.2
    assert (shares[1.15] - shares[0.85])[compensates].mean() > 0.05
    assert (shares[1.15] - shares[0.85])[reciprocates].mean() < -0.02


def _play(condition, n=6, seed=5, steps=4, perceive=None):
    env = BatchedInterviewEnv(n, observation="dict", split="heldout")
    if condition != "A":
        env.core.perceive = perceive or pc.perceiver(condition)
    obs, _ = env.reset(seed=seed)
    seen = [obs]
    for _ in range(steps):
        obs, *_ = env.step(reactive_reference_action(obs))
        seen.append(obs)
    return env, seen


def test_noise_condition_replaces_face_and_pose_only_and_is_deterministic():
    _, a = _play("A")
    env, b = _play("B-noise")
    _, b2 = _play("B-noise")
    for oa, ob, ob2 in zip(a, b, b2):
        for k in ob:
            assert np.array_equal(ob[k], ob2[k]), k  # one seed, one run
        assert np.array_equal(oa["speech"], ob["speech"])
        for j in (0, 1, 2, 6, 7, 9):  # audio and text features and progress untouched
            assert np.array_equal(oa["vector"][:, j], ob["vector"][:, j])
        assert not np.array_equal(oa["face"], ob["face"]) and not np.array_equal(oa["pose"], ob["pose"])
        assert np.all(ob["kappa"][:, 0] == 1.0)  # audio is not perceived here
        k = ob["kappa"][:, FACE]
        assert np.all((k >= 0) & (k < 1)) and k.std() > 0  # the extractor's κ, not a present / dropped bit
    assert np.all(b[-1]["history"][:, 9] != a[-1]["history"][:, 9])  # the reaction is read from the frames


def test_dropout_still_blanks_a_perceived_channel():
    env = BatchedInterviewEnv(8, observation="dict", split="heldout", modality_dropout=1.0)
    env.core.perceive = pc.perceiver("B-noise")
    obs, _ = env.reset(seed=1)
    assert np.all(obs["face"] == 0) and np.all(obs["pose"] == 0) and np.all(obs["kappa"] == 0)


def test_unknown_condition_and_missing_model_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown renderer condition 'C'"):
        pc.perceiver("C")
    with pytest.raises(ValueError, match="no perception-error model"):
        pc.perceiver("B-noise", noise_path=tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    with pytest.raises(ValueError, match="format"):
        pc.load_noise("B", bad)
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not a readable"):
        pc.load_avert(bad)


def test_rendered_condition_reads_rendered_frames(gl):
    env, seen = _play("B", n=2, steps=2)
    assert env.core.perceive.readings.frames == 3 * 2 * WINDOW  # greeting + 2 turns, 2 patients, a window each
    _, a = _play("A", n=2, steps=2)
    assert not np.array_equal(seen[-1]["face"], a[-1]["face"])
    assert np.all(seen[-1]["kappa"][:, FACE] < 1.0)
    env.core.perceive.readings.close()


def test_fitted_error_model_is_shipped_and_sane():
    import json

    data = json.loads(pc.NOISE_PATH.read_text())
    assert data["format"] == pc.NOISE_FORMAT and len(data["avert"]) == 1 + pc.N_AVERT_FEATURES
    for c in ("B", "B'"):
        model = data["conditions"][c]
        for name in pc.PerceptionNoise.CHANNELS:
            ch = model["channels"][name]
            assert ch["sd"] > 0 and np.isfinite(ch["a"]) and np.isfinite(ch["b"])
        # the extractor finds faces where the eye is on one, and seldom where it is not
        windows = model["windows"]
        assert len(windows) >= 100 and np.median([np.mean(w["face_confidence"]) for w in windows]) > 0.5
        assert model["quantiles"]["face_confidence_away"][10] < 0.5


def test_stable_needs_the_whole_interval_inside_the_margin():
    assert swap.verdict({"ci90": [-0.1, 0.12]}) == "stable"
    assert swap.verdict({"ci90": [-0.16, 0.0]}) == "undecided"
    assert swap.verdict({"ci90": [-0.4, -0.2]}) == "worse"
    assert swap.verdict({"ci90": [0.2, 0.3]}) == "better"


def test_renderer_swap_command_writes_tables_and_never_overwrites(tmp_path, capsys):
    from control.cli import main

    study = tmp_path / "study"
    for algo in ("ppo", "cem"):
        assert main(["train", "--algo", algo, "--episodes", "64", "--out", str(study / "runs" / f"{algo}_s0")]) == 0
    args = ["robustness", "--study", str(study), "--renderer", "swap", "--episodes", "6", "--conditions", "A",
            "B-noise", "--jobs", "1"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "ranking under B-noise" in printed
    import json

    summary = json.loads((study / "renderer_swap.json").read_text())
    assert set(summary["policies"]) == {"PPO s0", "CEM s0", "reactive rule", "reference rule (20-D)"}
    assert summary["conditions"] == ["A", "B-noise"] and summary["margin"] == 0.15
    for name in summary["policies"]:
        e = summary["policies"][name]["B-noise"]
        d = e["difference_from_A"]
        assert d["episodes"] == 6 and d["ci95"][0] <= d["ci90"][0] <= d["mean"] <= d["ci90"][1] <= d["ci95"][1]
        assert e["verdict"] == swap.verdict(d)
    for name in ("renderer_swap.md", "renderer_swap.csv", "renderer_swap.tex", "renderer_swap_ranking.md",
                 "renderer_swap.png"):
        assert (study / name).stat().st_size > 0, name
    assert "NaN" not in (study / "renderer_swap.json").read_text()
    assert main(args) == 2  # a finished table is never overwritten
    assert "never overwritten" in capsys.readouterr().err
    assert main(["robustness", "--study", str(study), "--renderer", "swap", "--conditions", "C",
                 "--out", str(tmp_path / "other")]) == 2
    assert "unknown renderer condition 'C'" in capsys.readouterr().err
    assert main(["robustness", "--study", str(study), "--conditions", "B"]) == 2  # needs --renderer swap


class _PerfectReader:
    """Readings equal to what each frame shows: the perceived features then differ from the
    synthesised ones only by the window's own sampling."""

    def __call__(self, states, patients, rngs):
        look = states["look"].astype(float)
        return {"face_confidence": look, "reliability": look, "aus": states["aus"], "pose": states["pose"]}


def _means(observation, perceive, n=64):
    env = BatchedInterviewEnv(n, observation=observation, split="heldout")
    env.core.perceive = perceive
    obs, _ = env.reset(seed=3)
    vectors = []
    for _ in range(6):
        act = reactive_reference_action(obs) if observation == "dict" else np.tile([10.0, 3.0, 0.3, 0.5, 1.0], (n, 1))
        obs, *_ = env.step(act)
        vectors.append(obs["vector"] if observation == "dict" else obs)
    return np.concatenate(vectors).mean(0)


def test_a_perfect_reader_perceives_what_is_synthesised():
    coef = [-6.0, 40.0, 20.0, 15.0, -10.0]  # separates the frame model's averted frames without reading errors
    a = _means("dict", None)
    b = _means("dict", pc.Perceiver(_PerfectReader(), coef))
    assert abs(b[3] - a[3]) < 0.06  # affect
    assert abs(b[4] - a[4]) < 0.08  # gaze aversion share
    assert abs(b[5] - a[5]) < 0.06  # head motion: the aversion's head turn is not counted as motion
    # the vector layout is perceived too
    v = _means("vector", pc.Perceiver(_PerfectReader(), coef))
    assert not np.allclose(v[3:6], _means("vector", None)[3:6])
