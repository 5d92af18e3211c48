"""Learner checkpoints, shared by TD3, PPO and CEM: atomic saves, format-checked loads, and the
numpy generator's state in a form ``torch.load(weights_only=True)`` accepts."""

from __future__ import annotations

import io
from contextlib import contextmanager
from dataclasses import fields
from pathlib import Path

import numpy as np
import torch

from twin.atomic import atomic_write_bytes


def atomic_torch_save(state: dict, path: str | Path) -> None:
    """``torch.save`` to a temporary file beside ``path``, then ``os.replace``: never a half file."""
    buffer = io.BytesIO()
    torch.save(state, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def read_checkpoint(path: str | Path, fmt: str, what: str) -> dict:
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch.load raises many types for a truncated or foreign file
        raise ValueError(f"{path} is not a readable {what} checkpoint ({type(error).__name__}: {error})") from None
    if not isinstance(state, dict) or state.get("format") != fmt:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise ValueError(f"{path} is not a {what} checkpoint of format {fmt} (found {found!r})")
    return state


def rng_state(rng: np.random.Generator) -> dict:
    """The numpy generator's state with its big integers as strings (``weights_only`` loading)."""
    state = rng.bit_generator.state
    return {"bit_generator": state["bit_generator"], "state": {k: str(v) for k, v in state["state"].items()},
            "has_uint32": int(state["has_uint32"]), "uinteger": int(state["uinteger"])}


def set_rng_state(rng: np.random.Generator, state: dict) -> None:
    rng.bit_generator.state = {**state, "state": {k: int(v) for k, v in state["state"].items()}}


def saved_config(config_cls, state: dict):
    """The learner config a checkpoint was saved with (fields this version no longer has are dropped)."""
    known = {f.name for f in fields(config_cls)}
    return config_cls(**{k: v for k, v in state["config"].items() if k in known})


@contextmanager
def rebuilding(path: str | Path, what: str):
    """Whatever goes wrong while rebuilding a learner from a checkpoint becomes one ValueError
    naming the file (errors that already name it pass through)."""
    try:
        yield
    except ValueError as error:
        if str(error).startswith(str(path)):
            raise
        raise ValueError(f"{path} does not match the {what} (ValueError: {error})") from None
    except (KeyError, RuntimeError, TypeError, AttributeError) as error:
        raise ValueError(f"{path} does not match the {what} ({type(error).__name__}: {error})") from None
