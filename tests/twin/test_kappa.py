"""κ: calibrated against a channel's held-out error, and the figures that say whether it predicts it."""

from __future__ import annotations

import numpy as np
import pytest

from twin import kappa as kp


def _synthetic(n, seed):
    """Diagnostics where blur (column 3) and noise (column 4) drive the errors, and one (column 7)
    is unrelated to them."""
    g = np.random.default_rng(seed)
    d = g.normal(size=(n, len(kp.DIAGNOSTICS)))
    face = np.exp(-1.0 + 0.6 * d[:, 3] + 0.2 * g.normal(size=n))
    pose = np.exp(1.0 + 0.5 * d[:, 4] + 0.3 * d[:, 3] ** 2 + 0.2 * g.normal(size=n))
    return d, {"face": face, "pose": pose}


def test_kappa_fitted_on_one_set_predicts_the_error_of_another():
    d, e = _synthetic(2000, 0)
    model = kp.KappaModel.fit(d, e, np.ones(len(d), bool))
    d2, e2 = _synthetic(1000, 1)
    kappa = model.kappa(d2, np.ones(len(d2)))
    for channel in kp.CHANNELS:
        figures = kp.predicts(kappa[channel], e2[channel])
        assert figures["kappa_error_spearman"] < -0.8 and figures["kappa_worst_quartile_auroc"] > 0.9
        # calibrated: the share within tolerance rises with κ and sits near it
        curve = kp.calibration(kappa[channel], e2[channel] <= kp.TOLERANCE[channel])
        assert curve[-1]["within"] > curve[0]["within"]
        assert np.mean([abs(c["kappa"] - c["within"]) for c in curve]) < 0.1
    # a missing face scales κ down with the face probability
    low = model.kappa(d2[:5], np.full(5, 0.1))
    assert np.all(low["face"] <= 0.1)


def test_kappa_survives_its_meta_and_refuses_another_layout():
    d, e = _synthetic(400, 2)
    model = kp.KappaModel.fit(d, e, np.ones(len(d), bool))
    again = kp.KappaModel.from_meta(model.params)
    assert np.allclose(again.predict(d, "face"), model.predict(d, "face"))
    assert kp.KappaModel.from_meta({"diagnostics": ["other"]}) is None
    assert kp.KappaModel.from_meta(None) is None
    with pytest.raises(ValueError, match="at least"):
        kp.KappaModel.fit(d[:10], {k: v[:10] for k, v in e.items()}, np.ones(10, bool))


def test_auroc_and_spearman():
    score = np.array([0.1, 0.4, 0.35, 0.8])
    assert kp.auroc(score, np.array([False, False, True, True])) == pytest.approx(0.75)
    assert kp.auroc(score, np.zeros(4, bool)) == 0.5
    assert kp.spearman([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)
    assert kp.spearman([1, 1, 1], [3, 2, 1]) == 0.0


def test_the_calibration_plot_is_written(tmp_path):
    d, e = _synthetic(400, 3)
    kappa = kp.KappaModel.fit(d, e, np.ones(len(d), bool)).kappa(d, np.ones(len(d)))
    curves = {"train": {c: kp.calibration(kappa[c], e[c] <= kp.TOLERANCE[c]) for c in kp.CHANNELS}}
    kp.calibration_plot(curves, tmp_path / "k.png")
    assert (tmp_path / "k.png").read_bytes()[:4] == b"\x89PNG"


def test_image_diagnostics_see_blur_and_noise():
    import cv2

    g = np.random.default_rng(0)
    sharp = np.zeros((96, 96, 3), np.uint8)
    sharp[:, ::8] = 255
    blurred = cv2.GaussianBlur(sharp, (9, 9), 3)
    noisy = np.clip(blurred.astype(int) + g.normal(0, 12, blurred.shape), 0, 255).astype(np.uint8)
    d = kp.image_diagnostics(np.stack([sharp, blurred, noisy]))
    assert d[0, 0] > d[1, 0]  # sharpness
    assert d[2, 1] > d[1, 1]  # noise
