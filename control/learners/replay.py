"""A fixed-size ring buffer of transitions (obs, action, reward, next_obs, done) for off-policy learners.

Sampling draws indices from a ``numpy.random.Generator`` the caller owns, so a run is reproducible
from its seed. ``done`` means *terminated* (no bootstrap); a time-limit truncation is not a done.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

FIELDS = ("obs", "action", "reward", "next_obs", "done", "discount")
# ``discount``: the factor on the bootstrap of an n-step transition (γ^n); NaN for a one-step
# transition, whose learner applies its own γ. Files written before it existed read as NaN.


class ReplayBuffer:
    """Keeps the most recent ``capacity`` transitions; the oldest is overwritten first."""

    def __init__(self, capacity: int, obs_dim: int, action_dim: int):
        if capacity < 1 or obs_dim < 1 or action_dim < 1:
            raise ValueError(f"capacity, obs_dim and action_dim must be >= 1, got {capacity}, {obs_dim}, {action_dim}")
        self.capacity, self.obs_dim, self.action_dim = int(capacity), int(obs_dim), int(action_dim)
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros((capacity, action_dim), np.float32)
        self.reward = np.zeros(capacity, np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.discount = np.full(capacity, np.nan, np.float32)
        self.next_index = 0  # where the next transition is written
        self.size = 0  # how many slots hold a transition

    def __len__(self) -> int:
        return self.size

    def add(self, obs, action, reward: float, next_obs, done: bool) -> None:
        obs, next_obs = self._checked("obs", obs, (self.obs_dim,)), self._checked("next_obs", next_obs, (self.obs_dim,))
        action = self._checked("action", action, (self.action_dim,))
        i = self.next_index
        self.obs[i], self.action[i], self.reward[i], self.next_obs[i], self.done[i] = (
            obs, action, float(reward), next_obs, float(bool(done)))
        self.discount[i] = np.nan
        self.next_index = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def add_batch(self, obs, action, reward, next_obs, done, discount=None) -> None:
        """Rows of transitions at once (a batched environment's step); ``discount`` per row for
        n-step transitions (None: one-step)."""
        obs, next_obs = np.asarray(obs, np.float32), np.asarray(next_obs, np.float32)
        action = np.asarray(action, np.float32)
        n = obs.shape[0]
        for name, value, width in (("obs", obs, self.obs_dim), ("next_obs", next_obs, self.obs_dim),
                                   ("action", action, self.action_dim)):
            if value.shape != (n, width):
                raise ValueError(f"{name} has shape {value.shape}, expected ({n}, {width})")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name} has a NaN or infinite entry")
        idx = (self.next_index + np.arange(n)) % self.capacity
        self.obs[idx], self.action[idx], self.next_obs[idx] = obs, action, next_obs
        self.reward[idx] = np.asarray(reward, np.float32)
        self.done[idx] = np.asarray(done, bool).astype(np.float32)
        self.discount[idx] = np.nan if discount is None else np.asarray(discount, np.float32)
        self.next_index = int((self.next_index + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``batch_size`` transitions drawn uniformly with replacement."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self.size, size=batch_size)
        return {name: getattr(self, name)[idx] for name in FIELDS}

    def save(self, path: str | Path) -> None:
        """Writes an .npz atomically: a temp file in the same folder, then ``os.replace``."""
        path = Path(path)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, next_index=self.next_index, size=self.size,
                         **{name: getattr(self, name) for name in FIELDS})
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def load(cls, path: str | Path) -> ReplayBuffer:
        try:
            with np.load(path) as data:
                arrays = {name: data[name] for name in (*FIELDS, "next_index", "size") if name in data.files}
        except Exception as error:  # np.load raises several types for a bad file
            raise ValueError(f"{path} is not a readable replay buffer file ({type(error).__name__}: {error})") from None
        missing = sorted(set(FIELDS) - {"discount"} - set(arrays)) + sorted({"next_index", "size"} - set(arrays))
        if missing:
            raise ValueError(f"{path} is not a readable replay buffer file (lacks {missing})")
        obs = arrays["obs"]
        if obs.ndim != 2 or arrays["action"].ndim != 2:
            raise ValueError(f"{path}: obs and action must be 2-D, got {obs.shape} and {arrays['action'].shape}")
        buffer = cls(obs.shape[0], obs.shape[1], arrays["action"].shape[1])
        for name in FIELDS:
            if name not in arrays:
                continue  # discount, in a file from before n-step transitions: NaN (one-step)
            expected = getattr(buffer, name).shape
            if arrays[name].shape != expected:
                raise ValueError(f"{path}: {name} has shape {arrays[name].shape}, expected {expected}")
            getattr(buffer, name)[:] = arrays[name]
        buffer.next_index, buffer.size = int(arrays["next_index"]), int(arrays["size"])
        if not (0 <= buffer.size <= buffer.capacity and 0 <= buffer.next_index < buffer.capacity):
            raise ValueError(f"{path}: size {buffer.size} / next_index {buffer.next_index} out of range")
        return buffer

    @staticmethod
    def _checked(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
        array = np.asarray(value, dtype=np.float32)
        if array.shape != shape:
            raise ValueError(f"{name} has shape {array.shape}, expected {shape}")
        return array
