"""Jerk-limited online references for a group of joints, with ruckig (community edition).

The community edition has no position limits and no intermediate waypoints, so targets are
clamped to the soft joint range here, and behaviours re-target mid-motion instead of using
waypoints. The known pitfalls are guarded: inputs are assigned as whole lists (assigning one
element of ruckig's vectors does nothing), a state already at its target with ~1e-14
velocities is snapped rather than planned, and every error result raises.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from ruckig import InputParameter, OutputParameter, Result, Ruckig, RuckigError, Synchronization

# Below these, a joint counts as at rest on its target (rad, rad/s, rad/s^2), and target
# velocities count as zero. ruckig raises on such near-zero motions; snapping instead moves the
# reference by at most 1e-6 rad, far under any limit's resolution.
_AT_TARGET_POS = 1e-6
_AT_REST_VEL = 1e-4
_AT_REST_ACC = 1e-2
# A target velocity is kept under the velocity limit by this factor, so ruckig can catch up.
_TARGET_VELOCITY_SHARE = 0.95


class TrajectoryError(RuntimeError):
    """ruckig rejected an input or failed to plan."""


class JointGroup:
    """Online ruckig generator for ``len(indices)`` joints sampled every ``dt_s`` seconds.

    ``indices`` index the twin's actuator vectors; limits and ranges are given for the group.
    ``state`` rows are the reference position, velocity and acceleration after each update.
    """

    def __init__(
        self,
        name: str,
        indices: Sequence[int],
        dt_s: float,
        max_velocity: np.ndarray,
        max_acceleration: np.ndarray,
        max_jerk: np.ndarray,
        soft_lo: np.ndarray,
        soft_hi: np.ndarray,
        initial_position: np.ndarray,
    ) -> None:
        self.name = name
        self.indices = np.asarray(indices, dtype=int)
        self.slice = _as_slice(self.indices)
        n = len(self.indices)
        self.dt_s = float(dt_s)
        self.soft_lo = np.asarray(soft_lo, dtype=float)
        self.soft_hi = np.asarray(soft_hi, dtype=float)
        self.max_velocity = np.asarray(max_velocity, dtype=float)
        self._otg = Ruckig(n, self.dt_s)
        self._inp = InputParameter(n)
        self._out = OutputParameter(n)
        # Joints of a group move independently: synchronising them costs time and buys nothing
        # here, since behaviours re-target each joint on its own schedule.
        self._inp.synchronization = Synchronization.No
        self._inp.max_velocity = self.max_velocity.tolist()
        self._inp.max_acceleration = [float(v) for v in max_acceleration]
        self._inp.max_jerk = [float(v) for v in max_jerk]
        self.state = np.zeros((3, n))
        self.position, self.velocity, self.acceleration = self.state  # views, updated in place
        start = np.clip(np.asarray(initial_position, dtype=float), self.soft_lo, self.soft_hi)
        self.target = start.copy()
        self.target_velocity = np.zeros(n)
        self.target_time_s = 0.0  # group time at which ``target`` was set
        self.time_s = 0.0
        self._inp.target_acceleration = [0.0] * n
        self._snap(start, np.zeros(n))

    @property
    def size(self) -> int:
        return len(self.indices)

    def set_target(
        self,
        position: np.ndarray,
        velocity: np.ndarray | None = None,
        min_duration_s: float | None = None,
    ) -> np.ndarray:
        """Re-target from the current reference state; returns the clamped target.

        Non-finite values raise ``ValueError``; positions outside the soft range are clamped
        (the documented policy), and a target velocity is zeroed where its position was clamped.
        """
        position = np.asarray(position, dtype=float)
        if position.shape != (self.size,) or not np.isfinite(position).all():
            raise ValueError(f"{self.name}: target position must be {self.size} finite values")
        clamped = np.clip(position, self.soft_lo, self.soft_hi)
        if velocity is None:
            target_velocity = np.zeros(self.size)
        else:
            target_velocity = np.asarray(velocity, dtype=float)
            if target_velocity.shape != (self.size,) or not np.isfinite(target_velocity).all():
                raise ValueError(f"{self.name}: target velocity must be {self.size} finite values")
            limit = _TARGET_VELOCITY_SHARE * self.max_velocity
            target_velocity = np.clip(target_velocity, -limit, limit)
            target_velocity[(clamped != position) | (np.abs(target_velocity) < _AT_REST_VEL)] = 0.0
        if min_duration_s is not None and not (math.isfinite(min_duration_s) and min_duration_s >= 0):
            raise ValueError(f"{self.name}: minimum duration must be finite and >= 0")
        self.target = clamped
        self.target_velocity = target_velocity
        self.target_time_s = self.time_s
        arrived = (
            np.abs(clamped - self.position).max() < _AT_TARGET_POS
            and np.abs(target_velocity - self.velocity).max() < _AT_REST_VEL
            and np.abs(self.acceleration).max() < _AT_REST_ACC
        )
        if arrived:
            # Already there: planning a ~zero motion has made ruckig raise; snap instead.
            self._snap(clamped, target_velocity)
            return clamped
        self._inp.target_position = clamped.tolist()
        self._inp.target_velocity = target_velocity.tolist()
        self._inp.minimum_duration = min_duration_s
        self.working = True
        self.moving = True
        return clamped

    def predicted_target(self) -> np.ndarray:
        """Where the last target is now, moving at its target velocity."""
        return self.target + self.target_velocity * (self.time_s - self.target_time_s)

    def update(self) -> None:
        """Advance the reference by one sample."""
        self.time_s += self.dt_s
        if not self.working:
            if self.moving:
                # A reached target that moves on: dead-reckon at its velocity until re-targeted.
                self.position += self.velocity * self.dt_s
            return
        try:
            result = self._otg.update(self._inp, self._out)
        except RuckigError as exc:
            raise TrajectoryError(f"{self.name}: ruckig failed for target {self.target}: {exc}") from None
        if result != Result.Working and result != Result.Finished:
            self.working = False
            raise TrajectoryError(f"{self.name}: ruckig returned {result!r} for target {self.target}")
        out = self._out
        self.state[0] = out.new_position
        self.state[1] = out.new_velocity
        self.state[2] = out.new_acceleration
        out.pass_to_input(self._inp)
        if result == Result.Finished:
            self._snap(self.target, self.target_velocity)

    def _snap(self, position: np.ndarray, velocity: np.ndarray) -> None:
        """Hold the reference on a reached target state; a target moving at ``velocity`` is
        followed by dead reckoning until the next re-target (the gaze tracker's case)."""
        self.position[:] = position
        self.velocity[:] = velocity
        self.acceleration[:] = 0.0
        self._inp.current_position = self.position.tolist()
        self._inp.current_velocity = self.velocity.tolist()
        self._inp.current_acceleration = [0.0] * self.size
        self._inp.minimum_duration = None
        self.working = False
        self.moving = bool(self.velocity.any())


def _as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """A slice when the indices are contiguous (cheaper to read and write)."""
    if len(indices) and np.all(np.diff(indices) == 1):
        return slice(int(indices[0]), int(indices[-1]) + 1)
    return indices
