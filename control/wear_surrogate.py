"""The wear surrogate: what one interview item costs the head, as a function of what the turn
did, fitted to closed-loop sessions on the twin.

life used per item ≈ c_time · item duration (s) + c_speech · robot speech (s)
                   + c_nod · nods + c_gain · nods · (immediacy gain² - 1)

(life used = Miner damage plus bearing-life fractions, summed over the 32 actuators). The
coefficients come from non-negative least squares (``scipy.optimize.nnls``) on items of
sessions driven by random constant actions; the fit error is reported on held-out sessions.
``python -m control.wear_surrogate`` refits and writes ``control/data/wear_surrogate.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dialogue.turns import ACTION_HIGH, ACTION_LOW

SURROGATE_PATH = Path(__file__).with_name("data") / "wear_surrogate.json"
FEATURES = ("duration_s", "robot_speech_s", "nods", "nods_x_gain2_minus_1")


def features(duration_s, robot_speech_s, nods, gain) -> np.ndarray:
    nods = np.asarray(nods, float)
    return np.stack([np.asarray(duration_s, float), np.asarray(robot_speech_s, float), nods,
                     nods * (np.asarray(gain, float) ** 2 - 1.0)], axis=-1)


def collect(sessions: int, seed: int = 0, log=None) -> list[dict]:
    """Items of ``sessions`` closed-loop interviews, each under one random constant action."""
    from control.session import Session

    rng = np.random.default_rng(seed)
    rows = []
    for k in range(sessions):
        action = ACTION_LOW + rng.random(5) * (ACTION_HIGH - ACTION_LOW)
        action[2] = rng.uniform(0.6, ACTION_HIGH[2])  # enough backchannels to see their cost
        result = Session(lambda obs, a=action: a, seed=seed + k).run()
        for step in result["steps"]:
            rows.append({"session": k, "gain": float(action[4]), **{key: step[key] for key in
                                                                     ("duration_s", "robot_speech_s", "nods",
                                                                      "life_used")}})
        if log:
            log(f"wear surrogate: session {k + 1}/{sessions}")
    return rows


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
        return np.array([float(data["coefficients"][k]) for k in FEATURES])
    except (OSError, ValueError, KeyError) as error:
        raise ValueError(f"wear surrogate {path} is unusable ({error}); refit with "
                         "`python -m control.wear_surrogate`") from None


if __name__ == "__main__":  # python -m control.wear_surrogate
    import sys

    from twin.atomic import atomic_write_text

    rows = collect(int(sys.argv[1]) if len(sys.argv) > 1 else 8, log=print)
    result = fit(rows)
    atomic_write_text(SURROGATE_PATH, json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
