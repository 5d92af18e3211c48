"""The wear surrogate: what one interview item costs the head, as a function of what the turn
did, fitted to closed-loop sessions on the twin.

life used per item ≈ c_time · item duration (s) + c_speech · robot speech (s)
                   + c_nod · nods + c_gain · nods · immediacy gain²

(life used = Miner damage plus bearing-life fractions, summed over the 32 actuators). The
coefficients come from non-negative least squares (``scipy.optimize.nnls``), and every feature is
non-negative, so more or larger nods never predict less wear. ``python -m control.experiments.fit_wear``
collects closed-loop items (random constant actions, the reference policy and a learned CEM
policy), refits and writes ``control/data/wear_surrogate.json``; the fit error is reported on
held-out sessions.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

SURROGATE_PATH = Path(__file__).with_name("data") / "wear_surrogate.json"
FEATURES = ("duration_s", "robot_speech_s", "nods", "nods_x_gain2")


def features(duration_s, robot_speech_s, nods, gain) -> np.ndarray:
    """The surrogate's features, broadcast together (the last axis: ``FEATURES``)."""
    duration_s, robot_speech_s, nods, gain = np.broadcast_arrays(*(np.asarray(v, float) for v in
                                                                   (duration_s, robot_speech_s, nods, gain)))
    return np.stack([duration_s, robot_speech_s, nods, nods * gain ** 2], axis=-1)


def fit(rows: list[dict], heldout_sessions: int = 2) -> dict:
    from scipy.optimize import nnls

    sessions = sorted({r["session"] for r in rows})
    test = set(sessions[-heldout_sessions:]) if len(sessions) > heldout_sessions else set()

    def xy(subset):
        x = features([r["duration_s"] for r in subset], [r["robot_speech_s"] for r in subset],
                     [r["nods"] for r in subset], [r["gain"] for r in subset])
        return x, np.array([r["life_used"] for r in subset])

    x, y = xy([r for r in rows if r["session"] not in test])
    coef, _ = nnls(x, y)
    out = {"coefficients": dict(zip(FEATURES, coef.tolist())), "train_items": len(y)}
    for name, subset in (("train", [r for r in rows if r["session"] not in test]),
                         ("heldout", [r for r in rows if r["session"] in test])):
        if subset:
            xs, ys = xy(subset)
            pred = xs @ coef
            out[f"{name}_r2"] = float(1 - np.sum((ys - pred) ** 2) / np.sum((ys - ys.mean()) ** 2))
            out[f"{name}_relative_rms"] = float(np.sqrt(np.mean((ys - pred) ** 2)) / ys.mean())
    return out


def load(path: Path = SURROGATE_PATH) -> np.ndarray:
    try:
        data = json.loads(Path(path).read_text())
        coef = np.array([float(data["coefficients"][k]) for k in FEATURES])
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ValueError(f"wear surrogate {path} is unusable ({error}); refit with "
                         "`python -m control.experiments.fit_wear`") from None
    if not (np.all(np.isfinite(coef)) and np.all(coef >= 0)):
        raise ValueError(f"wear surrogate {path}: coefficients must be finite and >= 0; refit with "
                         "`python -m control.experiments.fit_wear`")
    return coef
