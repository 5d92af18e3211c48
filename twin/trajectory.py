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
        hard_lo: np.ndarray | None = None,
        hard_hi: np.ndarray | None = None,
    ) -> None:
        self.name = name
        self.indices = np.asarray(indices, dtype=int)
        self.slice = _as_slice(self.indices)
        n = len(self.indices)
        self.dt_s = float(dt_s)
        self.soft_lo = np.asarray(soft_lo, dtype=float)
        self.soft_hi = np.asarray(soft_hi, dtype=float)
        self.hard_lo = self.soft_lo if hard_lo is None else np.asarray(hard_lo, dtype=float)
        self.hard_hi = self.soft_hi if hard_hi is None else np.asarray(hard_hi, dtype=float)
        self.max_velocity = np.asarray(max_velocity, dtype=float)
        self.max_acceleration = np.asarray(max_acceleration, dtype=float)
        self.max_jerk = np.asarray(max_jerk, dtype=float)
        self._otg = Ruckig(n, self.dt_s)
        self._inp = InputParameter(n)
        self._out = OutputParameter(n)
        # Joints of a group move independently: synchronising them costs time and buys nothing
        # here, since behaviours re-target each joint on its own schedule.
        self._inp.synchronization = Synchronization.No
        self._inp.max_velocity = self.max_velocity.tolist()
        self._inp.max_acceleration = self.max_acceleration.tolist()
        self._inp.max_jerk = self.max_jerk.tolist()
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
            # A moving target must be stoppable before the soft range ends: ruckig cannot
            # plan with position limits (community edition), so the speed is capped instead.
            limit = np.minimum(_TARGET_VELOCITY_SHARE * self.max_velocity,
                               self._stoppable_speed(clamped, target_velocity))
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
        # The reference state is the one truth: dead reckoning moves it without ruckig.
        self._inp.current_position = self.position.tolist()
        self._inp.current_velocity = self.velocity.tolist()
        self._inp.current_acceleration = self.acceleration.tolist()
        self._inp.target_position = clamped.tolist()
        self._inp.target_velocity = target_velocity.tolist()
        self._inp.minimum_duration = min_duration_s
        self.working = True
        self.moving = True
        return clamped

    def _stoppable_speed(self, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Largest speed from which each joint, moving in the direction of ``velocity``, can
        stop before its soft range ends, under the acceleration and jerk limits:
        stopping distance d(v) = v^2 / (2a) + v a / (2j), solved for v."""
        room = np.where(velocity >= 0, self.soft_hi - position, position - self.soft_lo)
        room = np.maximum(room, 0.0)
        a, j = self.max_acceleration, self.max_jerk
        c = a / (2.0 * j)
        return a * (np.sqrt(c * c + 2.0 * room / a) - c)

    def predicted_target(self) -> np.ndarray:
        """Where the last target is now, moving at its target velocity."""
        return self.target + self.target_velocity * (self.time_s - self.target_time_s)

    def update(self) -> None:
        """Advance the reference by one sample."""
        if not self.working and self.moving:
            # A reached target that moves on is dead-reckoned at its velocity until re-targeted;
            # once the soft range's end comes within stopping distance, a braking plan takes over.
            if np.any(np.abs(self.velocity) > self._stoppable_speed(self.position, self.velocity)):
                self.set_target(self.predicted_target())
            else:
                self.time_s += self.dt_s
                self.position += self.velocity * self.dt_s
                return
        self.time_s += self.dt_s
        if not self.working:
            return
        result = self._ruckig_update()
        if self._out.new_calculation and any(self._inp.target_velocity) and self._leaves_range():
            # Matching a fast target's velocity can need a run-up that leaves the joint range;
            # plan to the target at rest instead (the tracker re-targets next tick anyway).
            self.target_velocity = np.zeros(self.size)
            self._inp.target_velocity = [0.0] * self.size
            result = self._ruckig_update()
        if result != Result.Working and result != Result.Finished:
            self.working = False
            raise TrajectoryError(f"{self.name}: ruckig returned {result!r} for target {self.target}")
        out = self._out
        self.state[0] = out.new_position
        self.state[1] = out.new_velocity
        self.state[2] = out.new_acceleration
        out.pass_to_input(self._inp)
        if result == Result.Finished:
            # ruckig has carried each joint on at its target velocity past its own plan's end;
            # keep that state and dead-reckon from it.
            self._snap(self.position.copy(), self.target_velocity)

    def _ruckig_update(self) -> Result:
        try:
            return self._otg.update(self._inp, self._out)
        except RuckigError as exc:
            raise TrajectoryError(f"{self.name}: ruckig failed for target {self.target}: {exc}") from None

    def _leaves_range(self) -> bool:
        extrema = self._out.trajectory.position_extrema
        return any(e.min < lo or e.max > hi
                   for e, lo, hi in zip(extrema, self.hard_lo.tolist(), self.hard_hi.tolist()))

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
