"""What the learners share: observation-space shapes and checks, action bounds, checkpoint and
environment compatibility checks, and loading any saved learner by its format."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from control.interview.spaces import DICT_SHAPES, VECTOR_DIM

ALGOS = ("td3", "ppo", "cem")
# An anchored policy starts at its anchor; the anchor's logits are kept this far inside the
# sigmoid's range (0.02..0.98 of the span), where the gradient is still ~2 % of its peak.
ANCHOR_LOGIT_MAX = 3.9


# Assumption: the turn manager should listen on the learner's least certain tenth of turns. A
# learner's raw uncertainty (critic disagreement, policy σ, search spread) has its own units, so
# it is calibrated on training states: its 90th percentile there reads as the manager's threshold.
UNCERTAINTY_QUANTILE = 0.9


def calibrated_uncertainty(raw, reference: float | None) -> np.ndarray:
    """``raw`` on the turn manager's scale: ``reference`` (the calibration quantile) maps to its
    threshold; uncalibrated (None) passes ``raw`` through. float32, clipped to [0, 4] either way."""
    from control.learners.turn_manager import TurnManagerConfig

    raw = np.asarray(raw, np.float32)
    if reference is None:
        return np.clip(raw, 0.0, 4.0).astype(np.float32)
    return np.clip(TurnManagerConfig.uncertainty_threshold * raw / reference, 0.0, 4.0).astype(np.float32)


def uncertainty_reference(raw, quantile: float = UNCERTAINTY_QUANTILE) -> float | None:
    """The ``quantile`` of raw uncertainties (None when it is 0 or not finite: nothing to scale by)."""
    raw = np.asarray(raw, float).reshape(-1)
    raw = raw[np.isfinite(raw)]
    if raw.size == 0:
        return None
    q = float(np.quantile(raw, quantile))
    return q if q > 0 else None


# A state-dependent anchor: "reference" starts the policy at the hand-written reference rule's
# action for each observation (control.interview.reference: on the dict layout the refit reactive
# rule, which may follow the gaze response the history shows; on the vector layout the 20-D rule),
# and the network learns the residual (residual policy learning, Silver et al. 2018; Johannink et
# al. 2019).
PRIORS = ("reference",)


def check_anchor(anchor, action_dim: int | None = None) -> tuple[float, ...] | str | None:
    """None, a state-dependent prior (``PRIORS``), or finite numbers in [0, 1] (``action_dim`` of
    them when given; the learner checks the count against its action otherwise): the normalised
    action a policy starts at."""
    if anchor is None:
        return None
    if isinstance(anchor, str):
        if anchor not in PRIORS:
            raise ValueError(f"anchor must be numbers in [0, 1] (normalised action) or one of {PRIORS}, got {anchor!r}")
        if action_dim is not None and action_dim != 5:
            raise ValueError(f"the {anchor!r} anchor acts on the interview's 5 actions, not {action_dim}")
        return anchor
    try:
        values = np.asarray(anchor, float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"anchor must be numbers in [0, 1] (normalised action), got {anchor!r}") from None
    count = values.size if action_dim is None else action_dim
    if values.size == 0 or values.shape != (count,) or not np.all(np.isfinite(values)) \
            or np.any((values < 0) | (values > 1)):
        raise ValueError(f"anchor must be {count} finite numbers in [0, 1] (normalised action), got {anchor!r}")
    return tuple(float(v) for v in values)


def anchor_for(anchor, action_dim: int) -> tuple[float, ...] | None:
    """``anchor`` checked against a learner's action size."""
    return check_anchor(anchor, action_dim)


def anchor_logits(anchor, action_dim: int = 5) -> np.ndarray:
    """The pre-sigmoid values of ``anchor`` (zeros, the box centre, for None; zeros for a prior,
    whose state-dependent part is ``prior_logits``), clipped to ±ANCHOR_LOGIT_MAX."""
    if anchor is None or isinstance(anchor, str):
        return np.zeros(action_dim)
    return _logits(anchor)


def _logits(a01) -> np.ndarray:
    """log(a / (1 − a)) of normalised actions, clipped to ±ANCHOR_LOGIT_MAX."""
    a = np.clip(np.asarray(a01, float), 1e-6, 1 - 1e-6)
    return np.clip(np.log(a / (1 - a)), -ANCHOR_LOGIT_MAX, ANCHOR_LOGIT_MAX)


def is_prior(anchor) -> bool:
    """Whether ``anchor`` is state-dependent (``PRIORS``)."""
    return isinstance(anchor, str)


def prior_logits(anchor, obs) -> np.ndarray:
    """(n, 5) pre-sigmoid values of the prior's normalised action for each row of ``obs`` (a
    vector batch, or a dict / tensors with a "vector" part), clipped to ±ANCHOR_LOGIT_MAX."""
    from control.interview.reference import reactive_reference_action, reference_action
    from dialogue.turns import ACTION_HIGH, ACTION_LOW

    if anchor != "reference":
        raise ValueError(f"no state-dependent prior {anchor!r} (known: {PRIORS})")

    def rows(x):
        x = x.detach().cpu().numpy() if hasattr(x, "detach") else np.asarray(x)
        return np.asarray(x, np.float64).reshape(-1, x.shape[-1])

    if isinstance(obs, dict) and "history" in obs:
        action = reactive_reference_action({"vector": rows(obs["vector"]), "history": rows(obs["history"])})
    else:
        action = reference_action(rows(obs["vector"] if isinstance(obs, dict) else obs))
    return _logits((np.atleast_2d(action) - ACTION_LOW) / (ACTION_HIGH - ACTION_LOW))


def space_shapes(observation_space: gym.Space) -> dict[str, tuple[int, ...]]:
    """``{part: shape}`` of a single-env observation space: ``{"vector": (20,)}`` for a Box."""
    if isinstance(observation_space, gym.spaces.Dict):
        return {k: tuple(s.shape) for k, s in observation_space.spaces.items()}
    if isinstance(observation_space, gym.spaces.Box):
        return {"vector": tuple(observation_space.shape)}
    raise ValueError(f"observation space must be a Box or a Dict, got {type(observation_space).__name__}")


def check_space(shapes: dict[str, tuple[int, ...]], observation: str) -> None:
    """Refuses an observation space that is not ``observation``'s layout (a Dict may feed "vector")."""
    expected = {"vector": (VECTOR_DIM,)} if observation == "vector" else DICT_SHAPES
    if observation == "vector" and set(shapes) == set(DICT_SHAPES):
        expected = DICT_SHAPES
    if shapes != dict(expected):
        raise ValueError(f"observation space has parts {shapes}, expected the {observation!r} layout {dict(expected)}")


def space_from_shapes(shapes: dict[str, tuple[int, ...]]) -> gym.Space:
    boxes = {k: gym.spaces.Box(0.0, 1.0, shape=tuple(s), dtype=np.float32) for k, s in shapes.items()}
    return boxes["vector"] if set(boxes) == {"vector"} else gym.spaces.Dict(boxes)


def check_bounds(action_low, action_high) -> tuple[np.ndarray, np.ndarray]:
    low = np.asarray(action_low, np.float32).reshape(-1)
    high = np.asarray(action_high, np.float32).reshape(-1)
    if low.shape != high.shape or not np.all(high > low):
        raise ValueError(f"action bounds must have equal shapes and high > low, got {action_low}, {action_high}")
    return low, high


def check_saved(path, state: dict, observation_space, action_low, action_high) -> None:
    """Refuses a checkpoint made for another observation layout or other action bounds."""
    saved = {k: tuple(v) for k, v in state["observation_shapes"].items()}
    if observation_space is not None and space_shapes(observation_space) != saved:
        raise ValueError(f"{path} was made for observation shapes {saved}, expected {space_shapes(observation_space)}")
    for name, expected in (("action_low", action_low), ("action_high", action_high)):
        if expected is None:
            continue
        expected = np.asarray(expected, np.float32).reshape(-1)
        if expected.shape != np.shape(state[name]) or not np.allclose(expected, state[name]):
            raise ValueError(f"{path} was made for {name} {state[name]}, expected {expected.tolist()}")


def check_env(env, action_low: np.ndarray, action_high: np.ndarray) -> None:
    space = env.single_action_space
    if not isinstance(space, gym.spaces.Box) or space.shape != action_low.shape \
            or not (np.allclose(space.low, action_low) and np.allclose(space.high, action_high)):
        raise ValueError(f"env's action space {space} does not match the learner's bounds "
                         f"{action_low.tolist()}..{action_high.tolist()}")


def load_learner(path: str | Path, algo: str | None = None):
    """A saved learner of any of the three algorithms (ValueError naming the problem)."""
    import importlib

    import torch

    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise ValueError(f"checkpoint {path} does not exist") from None
    except Exception as error:
        raise ValueError(f"{path} is not a readable checkpoint ({type(error).__name__})") from None
    fmt = state.get("format", "") if isinstance(state, dict) else ""
    fmt = fmt if isinstance(fmt, str) else repr(fmt)
    formats = {a: importlib.import_module(f"control.learners.{a}").CHECKPOINT_FORMAT for a in ALGOS}
    found = next((a for a, f in formats.items() if fmt == f), None)
    older = next((a for a, f in formats.items() if fmt.startswith(f"ameca-sim/{a}/")), None) if found is None else None
    if older is not None:
        raise ValueError(f"{path} is a {older} checkpoint in an older format ({fmt!r}; this version reads "
                         f"{formats[older]!r}): train it again")
    if found is None:
        raise ValueError(f"{path} is not an ameca-sim learner checkpoint (format {fmt!r})")
    if algo is not None and found != algo:
        raise ValueError(f"{path} is a {found} checkpoint, expected {algo}")
    return getattr(importlib.import_module(f"control.learners.{found}"), found.upper()).load(path)
