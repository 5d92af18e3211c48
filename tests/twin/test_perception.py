"""The robot's perception of the patient from its eye camera: the shipped face extractor on
renders at known blendshape weights, pose and gaze."""

from __future__ import annotations

import numpy as np
import pytest

from twin import perception as pc


@pytest.fixture(scope="module")
def rig(gl):
    r = pc.Rig()
    yield r
    r.close()


@pytest.fixture(scope="module")
def extractor():
    return pc.Extractor.load()


def _truth(n, appearance="light_brown", light=1.0, **set_columns):
    """``n`` neutral states (no AU, centred pose, face in view); columns set by name."""
    truth = pc.Truth(np.zeros((n, len(pc.AUS))), np.zeros((n, len(pc.POSE))), np.ones(n, bool),
                     [appearance] * n, np.full(n, light))
    for name, values in set_columns.items():
        if name in pc.POSE:
            truth.pose[:, pc.POSE.index(name)] = values
        else:
            truth.aus[:, pc.AUS.index(name)] = values
    return truth


def _perceive(rig, extractor, truth, seed=0):
    return extractor(rig.render(truth, np.random.default_rng(seed)))


# Eye-in-head gaze is not read from the 96-px face frame (the iris moves about 2 px over its
# range); it is read from the gaze fovea (below).
@pytest.mark.parametrize("name", ["head_yaw", "head_pitch", "head_roll"])
@pytest.mark.parametrize("appearance", ["light_brown", "dark_bald"])  # fitted, never fitted
def test_perceived_pose_moves_with_the_truth_in_sign_and_rank(rig, extractor, name, appearance):
    lo, hi = pc.POSE_RANGE[name]
    # levels at least three times the measured error apart (yaw ±27°, 5 levels; pitch and roll
    # 30° and 23° wide, about 4° and 3° of error: 3 levels)
    levels = 5 if name == "head_yaw" else 3
    values = np.linspace(0.8 * lo, 0.8 * hi, levels)
    out = _perceive(rig, extractor, _truth(levels, appearance, **{name: values}))
    seen = out["pose"][:, pc.POSE.index(name)]
    assert np.all(np.diff(seen) > 0), (name, values, seen)  # rank
    mid = levels // 2  # the neutral pose
    assert np.sign(seen[0] - seen[mid]) == np.sign(values[0]) and np.sign(seen[-1] - seen[mid]) == np.sign(values[-1])


@pytest.fixture(scope="module")
def gaze_reader():
    return pc.GazeReader.load()


@pytest.mark.parametrize("name", ["gaze_yaw", "gaze_pitch"])
@pytest.mark.parametrize("appearance", ["light_brown", "dark_bald"])  # fitted, never fitted
def test_perceived_gaze_moves_with_the_truth_in_sign_and_rank(rig, gaze_reader, name, appearance):
    lo, hi = pc.POSE_RANGE[name]
    values = np.linspace(0.8 * lo, 0.8 * hi, 3)
    _, eyes = rig.render(_truth(3, appearance, **{name: values}), np.random.default_rng(0), fovea=True)
    seen = gaze_reader(eyes)[:, pc.POSE.index(name)]
    assert np.all(np.diff(seen) > 0), (name, values, seen)  # rank
    assert np.sign(seen[0] - seen[1]) == np.sign(values[0]) and np.sign(seen[2] - seen[1]) == np.sign(values[2])


def test_the_fovea_does_not_change_the_face_frames(rig):
    truth = _truth(2, head_yaw=np.array([0.0, 0.3]))
    alone = rig.render(truth, np.random.default_rng(4))
    frames, eyes = rig.render(truth, np.random.default_rng(4), fovea=True, fovea_rng=np.random.default_rng(9))
    assert np.array_equal(alone, frames) and eyes.shape == frames.shape and not np.array_equal(eyes, frames)


# The jaw over its whole range and blinks are read (at an interviewee's speaking range the jaw
# only at r ≈ 0.56, blinks at 0.89: docs/perception.md); the smile and the brows are not read
# reliably enough to rank three levels, so they are not claimed here.
@pytest.mark.parametrize("au", ["AU26", "AU45"])
def test_perceived_action_units_move_with_the_blendshapes(rig, extractor, au):
    out = _perceive(rig, extractor, _truth(3, **{au: np.array([0.0, 2.5, 5.0])}))
    seen = out["aus"][:, pc.AUS.index(au)]
    assert np.all(np.diff(seen) > 0), (au, seen)


def test_no_face_when_the_robot_looks_away_and_the_reliability_says_so(rig, extractor):
    truth = _truth(8)
    truth.face[4:] = False  # the robot's eye turned 15-30° off the patient
    out = _perceive(rig, extractor, truth)
    conf, kappa = out["face_confidence"], out["reliability"]
    assert conf[:4].min() > 0.5 > conf[4:].max(), conf
    assert kappa[:4].min() > kappa[4:].max() and np.all((kappa >= 0) & (kappa <= conf)), kappa


def test_bad_frames_and_weights_are_refused(tmp_path, extractor):
    with pytest.raises(ValueError, match="frames must be"):
        extractor(np.zeros((2, 10, 10, 3), np.uint8))
    bad = tmp_path / "w.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable face extractor"):
        pc.Extractor.load(bad)
    with pytest.raises(ValueError, match="no face extractor weights"):
        pc.Extractor.load(tmp_path / "missing.pt")
    with pytest.raises(ValueError, match="not a readable gaze reader"):
        pc.GazeReader.load(bad)
    with pytest.raises(ValueError, match="format is not ameca-sim/gaze-reader/1"):
        pc.GazeReader.load(pc.WEIGHTS_PATH)  # the face extractor's file is not a gaze reader
    with pytest.raises(ValueError, match="fovea frames must be"):
        pc.GazeReader()(np.zeros((1, 96, 96), np.uint8))


def test_the_shipped_weights_are_small_and_say_how_they_were_fitted():
    assert pc.GAZE_WEIGHTS_PATH.stat().st_size < 1_000_000 and pc.GazeReader.load().meta["frames"] > 0
    assert pc.WEIGHTS_PATH.stat().st_size < 1_000_000
    meta = pc.Extractor.load().meta
    assert meta["train_appearances"] == list(pc.TRAIN_APPEARANCES) and meta["frames"] >= 1000


def test_one_seed_refits_the_same_weights(rig, tmp_path):
    args = ["train", "--frames", "32", "--epochs", "2", "--seed", "3"]
    assert pc.main([*args, "--out", str(tmp_path / "a.pt")]) == 0
    assert pc.main([*args, "--out", str(tmp_path / "b.pt")]) == 0
    a, b = pc.Extractor.load(tmp_path / "a.pt"), pc.Extractor.load(tmp_path / "b.pt")
    for (name, x), y in zip(a.net.state_dict().items(), b.net.state_dict().values()):
        assert x.equal(y), name
    assert a.meta == {**b.meta, "fit_s": a.meta["fit_s"]}  # everything but the wall time


def test_evaluate_reports_kappa_per_channel_and_writes_its_plot(rig, tmp_path, capsys):
    import json

    plot = tmp_path / "k.png"
    assert pc.main(["evaluate", "--frames", "32", "--json", "--plot", str(plot)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result) == {"train_appearances", "heldout_appearances", "heldout_lighting"}
    for entry in result.values():
        for channel in ("face", "pose"):
            for level in ("frame", "window"):
                figures = entry["kappa"][channel][level]
                assert -1.0 <= figures["kappa_error_spearman"] <= 1.0
                assert 0.0 <= figures["kappa_worst_quartile_auroc"] <= 1.0
        assert entry["fixation_error_rms_deg"] > 0 and entry["au_r_by_appearance"]
    assert plot.read_bytes()[:4] == b"\x89PNG"


def test_the_shipped_extractor_carries_its_kappa_calibration():
    from twin.kappa import CHANNELS, KappaModel

    meta = pc.Extractor.load().meta
    model = KappaModel.from_meta(meta.get("kappa"))
    assert model is not None and all(model.params["channels"][c]["frames"] >= 500 for c in CHANNELS)


def test_the_contact_sheet_shows_every_appearance(rig, tmp_path):
    import cv2

    path = pc.contact_sheet(tmp_path / "s.png", frames=2)
    sheet = cv2.imread(str(path))
    n = len(pc.TRAIN_APPEARANCES) + len(pc.HELDOUT_APPEARANCES)
    assert sheet.shape[:2] == (2 * n * pc.FRAME, 2 * pc.FRAME)
