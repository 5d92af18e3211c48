"""The eye camera's flaws and the twin's measured fixation error and eye motion."""

from __future__ import annotations

import json

import numpy as np
import pytest

from twin import camera as cm


def _frame(value=128):
    f = np.full((96, 96, 3), value, np.uint8)
    f[30:60, 40:56] = 220  # an edge for the blur to smear
    return f


def test_a_perfect_camera_changes_nothing():
    f = _frame()
    state = cm.CameraFlaws.state(0.0, 90, 1.0)
    assert np.array_equal(cm.CameraFlaws.none().apply(f, state, 300.0, np.random.default_rng(0)), f)


def test_flaws_are_deterministic_and_each_one_acts():
    flaws, f = cm.CameraFlaws(), _frame()
    still = cm.CameraFlaws.state(0.0, 90, 1.0)
    a = flaws.apply(f, still, 0.0, np.random.default_rng(1))
    assert np.array_equal(a, flaws.apply(f, still, 0.0, np.random.default_rng(1)))
    assert 0 < np.abs(a.astype(int) - f).mean() < 10  # noise and compression, not a new picture
    # motion blur: a saccade smears the patch's edges (in whichever direction it moves)
    fast = flaws.apply(f, still, 300.0, np.random.default_rng(1))

    def edges(x):
        g = x[:, :, 0].astype(float)
        return sum(np.sort(np.abs(np.diff(g, axis=k)).ravel())[-60:].sum() for k in (0, 1))

    assert edges(fast) < 0.7 * edges(a)
    # exposure: one stop over brightens, and saturates the bright patch
    over = flaws.apply(f, cm.CameraFlaws.state(1.0, 90, 1.0), 0.0, np.random.default_rng(1))
    assert over.mean() > 1.5 * a.mean() and over[40, 48].min() == 255
    # a dim room needs gain: the same level, more noise
    dim = flaws.apply(f, cm.CameraFlaws.state(0.0, 90, 0.5), 0.0, np.random.default_rng(1))
    flat = (slice(70, 90), slice(5, 30))
    assert abs(dim[flat].mean() - a[flat].mean()) < 3 and dim[flat].std() > 1.3 * a[flat].std()


def test_blur_length_follows_speed_shutter_and_field_of_view():
    flaws = cm.CameraFlaws()
    assert flaws.blur_px(60.0, 96, 20.0) == pytest.approx(60.0 / 60.0 * 96 / 20.0)
    assert flaws.blur_px(60.0, 96, 6.0) > 3 * flaws.blur_px(60.0, 96, 20.0)  # the fovea blurs more
    k = cm.line_kernel(7.5, 0.3)
    assert k.sum() == pytest.approx(1.0) and (k > 0).sum() >= 7


def test_the_shipped_measurement_is_the_twins_and_draws_jointly():
    motion = cm.Motion()
    assert motion.meta["format"] == cm.MOTION_FORMAT and "listening" in motion.meta["source"]
    assert 0.1 < motion.fixation_rms_deg < 5.0  # the twin's own gaze error, not an assumed constant
    offset, speed = motion.draw(np.random.default_rng(0), 4000, consecutive=False)
    assert offset.shape == (4000, 2) and np.degrees(np.sqrt((offset ** 2).sum(1).mean())) == pytest.approx(
        motion.fixation_rms_deg, rel=0.25)
    # error and speed come as measured pairs: frames caught moving are the frames off target
    err = np.degrees(np.hypot(offset[:, 0], offset[:, 1]))
    assert np.corrcoef(np.log(err + 1e-3), np.log(speed + 1e-3))[0, 1] > 0.2
    a = motion.draw(np.random.default_rng(5), 8)
    assert all(np.array_equal(x, y) for x, y in zip(a, motion.draw(np.random.default_rng(5), 8)))


def test_a_fresh_measurement_reproduces(tmp_path):
    out = cm.write_measurement(tmp_path / "m.json", seconds=6.0, seed=0)
    again = cm.measure(seconds=6.0, seed=0)
    assert out["pairs"] == again["pairs"] and len(out["pairs"]) > 50
    assert cm.Motion(tmp_path / "m.json").pairs.shape == (len(out["pairs"]), 2)


@pytest.mark.parametrize("content, message", [
    ("{nope", "not a readable camera-motion measurement"),
    ('{"format": "other"}', "format is not"),
    ('{"format": "ameca-sim/camera-motion/1", "pairs": "x"}', "field pairs"),
    ('{"format": "ameca-sim/camera-motion/1", "pairs": [[0.1, 1.0]]}', "field pairs"),
])
def test_a_bad_measurement_file_is_refused_in_one_line(tmp_path, content, message):
    path = tmp_path / "m.json"
    path.write_text(content)
    with pytest.raises(ValueError, match=message) as info:
        cm.Motion(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    bad = {"format": cm.MOTION_FORMAT, "pairs": [[0.1, 1.0]] * 11 + [[float("nan"), 1.0]]}
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="finite"):
        cm.Motion(path)
    with pytest.raises(ValueError, match="measure-camera"):
        cm.Motion(tmp_path / "missing.json")
