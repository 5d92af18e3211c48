"""Refit the wear surrogate (``control.interview.wear_surrogate``) to closed-loop interviews on the twin.

``python -m control.experiments.fit_wear [SESSIONS]`` (default 12): a third of the sessions under random
constant actions (with enough backchannels to see their cost), a third under the reference policy
and a third under a CEM timing policy trained for the fit (3 000 episodes, seconds); the last two
sessions of each kind are held out for the reported error. Writes
``control/data/wear_surrogate.json``.
"""

from __future__ import annotations

import json
import sys
import tempfile

import numpy as np

from control.closed_loop.session import Session, policy_from
from control.interview.wear_surrogate import SURROGATE_PATH, fit
from dialogue.turns import ACTION_HIGH, ACTION_LOW

STEP_KEYS = ("duration_s", "robot_speech_s", "nods", "life_used")


def _learned_policy(seed: int):
    from control.experiments.train import RunConfig, run

    folder = tempfile.mkdtemp(prefix="ameca-wear-fit-")
    run(RunConfig(algo="cem", episodes=3000, seed=seed), folder)
    return policy_from(f"{folder}/final.pt")


def collect(sessions: int = 12, seed: int = 0, log=None, learned=None) -> list[dict]:
    """Items of ``sessions`` closed-loop interviews (random constants, reference, learned CEM;
    ``learned``: a ``session.Controller`` to use instead of training one)."""
    rng = np.random.default_rng(seed)
    learned = learned if learned is not None else _learned_policy(seed)
    reference = policy_from("reference")
    rows = []
    for k in range(sessions):
        kind = ("constant", "reference", "learned")[k % 3]
        if kind == "constant":
            action = ACTION_LOW + rng.random(5) * (ACTION_HIGH - ACTION_LOW)
            action[2] = rng.uniform(0.6, ACTION_HIGH[2])  # enough backchannels to see their cost
            session = Session(lambda obs, a=action: a, seed=seed + k)
        else:
            session = (reference if kind == "reference" else learned).session(seed=seed + k)
        for step in session.run()["steps"]:
            rows.append({"session": k, "gain": float(step["action"][4]), **{key: step[key] for key in STEP_KEYS}})
        if log:
            log(f"wear surrogate: session {k + 1}/{sessions} ({kind})")
    return rows


if __name__ == "__main__":  # python -m control.experiments.fit_wear [SESSIONS]
    from twin.atomic import atomic_write_text

    result = fit(collect(int(sys.argv[1]) if len(sys.argv) > 1 else 12, log=print), heldout_sessions=3)
    atomic_write_text(SURROGATE_PATH, json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
