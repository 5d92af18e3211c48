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


NUDGE_RAD = 1e-9  # far below any tracking tolerance; see _nudged_update
# Stops may end this far past a soft-range end: floating-point rounding of ruckig's polynomials.
_STOP_SLACK_RAD = 1e-10


def stopping_distance(v: float, a: float, a_max: float, j_max: float) -> float:
    """How far a joint moving at ``v`` with acceleration ``a`` travels (in the direction of
    ``v``) before it can be at rest, braking as hard as the acceleration and jerk limits allow:
    the jerk takes the acceleration to -a_max (or to the triangular peak), holds it, and
    releases it to 0 as the velocity reaches 0. Exact for piecewise-constant jerk."""
    if v < 0 or (v == 0 and a < 0):  # mirror: measure in the direction of motion
        v, a = -v, -a
    if v == 0.0 and a == 0.0:
        return 0.0
    segments = _brake_segments(v, a, a_max, j_max)
    x = 0.0
    for duration, jerk in segments:
        x += v * duration + 0.5 * a * duration**2 + jerk * duration**3 / 6.0
        v += a * duration + 0.5 * jerk * duration**2
        a += jerk * duration
    return max(0.0, x)


def _brake_segments(v: float, a: float, a_max: float, j_max: float) -> list[tuple[float, float]]:
    """Constant-jerk segments that bring (v > 0, a) to rest fastest; the last one ends where the
    velocity first reaches 0."""
    # Releasing the current deceleration alone would already stop the joint: it stops on the way.
    if a < 0 and v - a * a / (2.0 * j_max) <= 0:  # releasing at +j sheds a^2 / (2j)
        # Solve v + a t + j t^2 / 2 = 0 for the first root, releasing at +j.
        disc = a * a - 2.0 * j_max * v
        t = (-a - math.sqrt(max(0.0, disc))) / j_max
        return [(max(0.0, t), j_max)]
    peak = math.sqrt(0.5 * a * a + v * j_max)  # triangular profile's peak deceleration
    if peak <= a_max:
        return [((a + peak) / j_max, -j_max), (peak / j_max, j_max)]
    t1 = (a + a_max) / j_max
    v1 = v + a * t1 - 0.5 * j_max * t1 * t1
    t2 = max(0.0, (v1 - a_max * a_max / (2.0 * j_max)) / a_max)
    return [(t1, -j_max), (t2, 0.0), (a_max / j_max, j_max)]


def _advance(v: float, a: float, segments: list[tuple[float, float]], dt: float) -> tuple[float, float, float]:
    """Distance, velocity and acceleration after ``dt`` along constant-jerk ``segments`` (at
    rest once they end)."""
    x = 0.0
    for duration, jerk in segments:
        step = min(duration, dt)
        x += v * step + 0.5 * a * step**2 + jerk * step**3 / 6.0
        v += a * step + 0.5 * jerk * step**2
        a += jerk * step
        dt -= step
        if dt <= 0:
            return x, v, a
    return x + v * dt, v, a  # the segments end with the acceleration released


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
        # Python-float copies for the per-call arithmetic of set_target.
        self._lo, self._hi = self.soft_lo.tolist(), self.soft_hi.tolist()
        self._amax = self.max_acceleration.tolist()
        self._half_a_over_j = (self.max_acceleration / (2.0 * self.max_jerk)).tolist()
        self._vcap = (_TARGET_VELOCITY_SHARE * self.max_velocity).tolist()
        self._jmax = self.max_jerk.tolist()
        # No stop from within the limits takes longer than this; closer to a range end, samples
        # are checked for a stop inside the range.
        self._reach = [stopping_distance(v, a, a, j) for v, a, j in zip(self.max_velocity.tolist(), self._amax, self._jmax)]
        self._inner_lo = [lo + r for lo, r in zip(self._lo, self._reach)]
        self._inner_hi = [hi - r for hi, r in zip(self._hi, self._reach)]
        self._unsafe = [False] * n
        self.braked = 0  # ticks on which a plan was overridden by braking (a count for tests)
        self.state = np.zeros((3, n))
        self.position, self.velocity, self.acceleration = self.state  # views, updated in place
        start = np.clip(np.asarray(initial_position, dtype=float), self.soft_lo, self.soft_hi)
        self.target = start.copy()
        self.target_velocity = np.zeros(n)
        self.target_time_s = 0.0  # group time at which ``target`` was set
        self.time_s = 0.0
        self._inp.target_acceleration = [0.0] * n
        self._moving_target = False
        self._snap(start, np.zeros(n))

    @property
    def size(self) -> int:
        return len(self.indices)

    def set_target(
        self,
        position: Sequence[float],
        velocity: Sequence[float] | None = None,
        min_duration_s: float | None = None,
    ) -> np.ndarray:
        """Re-target from the current reference state; returns the clamped target.

        Non-finite values raise ``ValueError``; positions outside the soft range are clamped
        (the documented policy), and a target velocity is zeroed where its position was clamped.
        Works on Python floats: groups hold 1-12 joints, where numpy's per-call cost dominates.
        """
        position = [float(p) for p in position]
        if len(position) != self.size or not all(map(math.isfinite, position)):
            raise ValueError(f"{self.name}: target position must be {self.size} finite values")
        clamped = [min(max(p, lo), hi) for p, lo, hi in zip(position, self._lo, self._hi)]
        if velocity is None:
            target_velocity = [0.0] * self.size
        else:
            target_velocity = [float(v) for v in velocity]
            if len(target_velocity) != self.size or not all(map(math.isfinite, target_velocity)):
                raise ValueError(f"{self.name}: target velocity must be {self.size} finite values")
            # A moving target must be stoppable before the soft range ends: ruckig cannot
            # plan with position limits (community edition), so the speed is capped instead.
            target_velocity = [
                0.0 if c != p or abs(v) < _AT_REST_VEL
                else math.copysign(min(abs(v), vmax, self._stoppable(c, v, k)), v)
                for k, (v, c, p, vmax) in enumerate(zip(target_velocity, clamped, position, self._vcap))
            ]
        if min_duration_s is not None and not (math.isfinite(min_duration_s) and min_duration_s >= 0):
            raise ValueError(f"{self.name}: minimum duration must be finite and >= 0")
        self.target = np.array(clamped)
        self.target_velocity = np.array(target_velocity)
        self.target_time_s = self.time_s
        current = self.state.tolist()
        arrived = [
            abs(c - q) < _AT_TARGET_POS and abs(tv - v) < _AT_REST_VEL and abs(a) < _AT_REST_ACC
            for c, q, tv, v, a in zip(clamped, current[0], target_velocity, current[1], current[2])
        ]
        if all(arrived):
            # Already there: planning a ~zero motion has made ruckig raise; snap instead.
            self._snap(self.target, self.target_velocity)
            return self.target
        for k in (k for k, done in enumerate(arrived) if done):
            # Same for single joints: an exactly equal state plans fine, a near-equal one may not.
            current[0][k], current[1][k], current[2][k] = clamped[k], target_velocity[k], 0.0
        if any(arrived):
            self.state[:] = current
        # The reference state is the one truth: dead reckoning moves it without ruckig.
        inp = self._inp
        inp.current_position, inp.current_velocity, inp.current_acceleration = current
        inp.target_position = clamped
        inp.target_velocity = target_velocity
        self._moving_target = any(target_velocity)
        inp.minimum_duration = min_duration_s
        self.working = True
        self.moving = True
        return self.target

    def _stoppable(self, position: float, velocity: float, k: int) -> float:
        """Largest speed from which joint ``k``, moving in the direction of ``velocity``, can
        stop before its soft range ends under its acceleration and jerk limits: the stopping
        distance d(v) = v^2 / (2a) + v a / (2j), solved for v."""
        room = max(0.0, self._hi[k] - position if velocity >= 0 else position - self._lo[k])
        a, c = self._amax[k], self._half_a_over_j[k]
        return a * (math.sqrt(c * c + 2.0 * room / a) - c)  # inverts stopping_distance(v, 0)

    def _brake_time(self) -> float:
        """Group time by which dead reckoning must hand over to a braking plan."""
        earliest = math.inf
        for k, (q, v) in enumerate(zip(self.position.tolist(), self.velocity.tolist())):
            if v:
                speed = abs(v)
                a, c = self._amax[k], self._half_a_over_j[k]
                room = max(0.0, self._hi[k] - q if v > 0 else q - self._lo[k])
                stop = speed * speed / (2.0 * a) + speed * c
                earliest = min(earliest, (room - stop) / speed)
        return self.time_s + earliest - self.dt_s

    def predicted_target(self) -> np.ndarray:
        """Where the last target is now, moving at its target velocity."""
        return self.target + self.target_velocity * (self.time_s - self.target_time_s)

    def update(self) -> None:
        """Advance the reference by one sample."""
        if not self.working and self.moving:
            # A reached target that moves on is dead-reckoned at its velocity until re-targeted;
            # once the soft range's end comes within stopping distance, a braking plan takes over.
            if self.time_s >= self._brake_by_s:
                self.set_target(self.predicted_target())
            else:
                self.time_s += self.dt_s
                self.position += self.velocity * self.dt_s
                return
        self.time_s += self.dt_s
        if not self.working:
            return
        result = self._ruckig_update()
        if self._out.new_calculation and result in (Result.Working, Result.Finished) and self._leaves_range():
            result = self._replan_inside()
        if result != Result.Working and result != Result.Finished:
            self.working = False
            raise TrajectoryError(f"{self.name}: ruckig returned {result!r} for target {self.target}")
        out = self._out
        new = [out.new_position, out.new_velocity, out.new_acceleration]
        if self._unstoppable(new):
            new = self._braked(new)
            result = Result.Working
            # Every joint now plans to rest (as ruckig's input says), the braked ones where they stop.
            self.target_velocity = np.zeros(self.size)
            self._moving_target = False
            self._inp.minimum_duration = None
            self._inp.target_position, self._inp.target_velocity = list(self.target), [0.0] * self.size
            self.state[:] = new
            self._inp.current_position, self._inp.current_velocity, self._inp.current_acceleration = new
            return
        self.state[:] = new
        out.pass_to_input(self._inp)
        if result == Result.Finished:
            # ruckig has carried each joint on at its target velocity past its own plan's end;
            # keep that state and dead-reckon from it.
            self._snap(self.position.copy(), self.target_velocity)

    def _unstoppable(self, new: list[list[float]]) -> bool:
        """Whether any joint of a planned sample could no longer stop inside the soft range.
        ruckig's plans can cut a brake short when re-targeted at the acceleration limit (seen
        in fuzzing: a reference then left the range by 0.3 deg), so every sample is checked;
        joints farther from their limits than any stop can take are skipped cheaply."""
        if all(lo < q < hi for q, lo, hi in zip(new[0], self._inner_lo, self._inner_hi)):
            return False  # the common case: every joint farther from its range ends than any stop
        flagged = False
        for k, (q, v, a) in enumerate(zip(*new)):
            if not self._lo[k] <= q <= self._hi[k]:
                # ruckig's last sample of a plan ending on a range end may overshoot it by ~1e-9
                # rad (polynomial rounding): held on the end. Larger exits are braked below.
                q = new[0][k] = min(max(q, self._lo[k]), self._hi[k])
            up = v > 0 or (v == 0 and a > 0)
            room = self._hi[k] - q if up else q - self._lo[k]
            if room >= self._reach[k]:
                continue
            if stopping_distance(v, a, self._amax[k], self._jmax[k]) > room + _STOP_SLACK_RAD:
                flagged = True
                self._unsafe[k] = True
        return flagged

    def _braked(self, new: list[list[float]]) -> list[list[float]]:
        """Replace each flagged joint's sample by one tick of the hardest braking its limits
        allow from its previous state (stoppable, by induction), aimed at rest where it stops."""
        prev = (self._inp.current_position, self._inp.current_velocity, self._inp.current_acceleration)
        new = [list(row) for row in new]
        for k, flagged in enumerate(self._unsafe):
            if not flagged:
                continue
            self._unsafe[k] = False
            q, v, a = prev[0][k], prev[1][k], prev[2][k]
            sign = 1.0 if v > 0 or (v == 0 and a > 0) else -1.0
            stop = min(max(q + sign * stopping_distance(v, a, self._amax[k], self._jmax[k]), self._lo[k]), self._hi[k])
            if sign * v <= 0 and sign * a <= 0:
                new[0][k], new[1][k], new[2][k] = stop, 0.0, 0.0
            else:
                x, vv, aa = _advance(sign * v, sign * a, self._brake_plan(sign * v, sign * a, k), self.dt_s)
                new[0][k], new[1][k], new[2][k] = q + sign * x, sign * vv, sign * aa
            self.target[k] = stop
            self.target_velocity[k] = 0.0
        self.braked += 1
        return new

    def _brake_plan(self, v: float, a: float, k: int) -> list[tuple[float, float]]:
        """Jerk-limited segments ending with the acceleration at 0. Where releasing the present
        deceleration alone stops the joint, the release runs to its end: the joint stops on the
        way (at the stopping distance) and creeps back a little, away from the range end."""
        j = self._jmax[k]
        if a < 0 and v - a * a / (2.0 * j) <= 0:
            return [(-a / j, j)]
        return _brake_segments(v, a, self._amax[k], j) if v > 0 or a > 0 else []

    def _ruckig_update(self) -> Result:
        try:
            return self._otg.update(self._inp, self._out)
        except RuckigError as exc:
            # ruckig's planner is ill-conditioned for motions tiny against the limits (for
            # example 1e-8 rad with 1e-4 rad/s to shed). Such joints are snapped onto their
            # target state, by a step that even as a finite difference stays within a fifth of
            # the jerk limit, and the plan is retried once.
            if not self._snap_tiny_motions():
                return self._nudged_update(exc)
        try:
            return self._otg.update(self._inp, self._out)
        except RuckigError as exc:
            return self._nudged_update(exc)

    def _nudged_update(self, first: Exception) -> Result:
        """Retry with each target position moved ``NUDGE_RAD`` towards its joint's current
        position: ruckig's planner fails on moves within an ulp or two of a profile boundary
        (a distance of 2 a_max^3 / j_max^2, for one); a nanoradian shorter move is off it, and
        still inside the soft range because it is between the joint and a valid target."""
        nudged = [t - NUDGE_RAD * math.copysign(1.0, t - c) if t != c else t
                  for t, c in zip(self._inp.target_position, self._inp.current_position)]
        original = list(self._inp.target_position)
        self._inp.target_position = nudged
        try:
            return self._otg.update(self._inp, self._out)
        except RuckigError:
            self._inp.target_position = original
            raise TrajectoryError(f"{self.name}: ruckig failed for target {self.target}: {first}") from None

    def _snap_tiny_motions(self) -> bool:
        dt, snapped = self.dt_s, False
        current = [list(self._inp.current_position), list(self._inp.current_velocity),
                   list(self._inp.current_acceleration)]
        for k, (p, v, tp, tv, j) in enumerate(zip(current[0], current[1], self.target.tolist(),
                                                  self.target_velocity.tolist(), self.max_jerk.tolist())):
            if abs(tp - p) <= 0.2 * j * dt**3 and abs(tv - v) <= 0.2 * j * dt**2:
                current[0][k], current[1][k], current[2][k] = tp, tv, 0.0
                snapped = True
        if snapped:
            self._inp.current_position, self._inp.current_velocity, self._inp.current_acceleration = current
        return snapped

    def _replan_inside(self) -> Result:
        """A new plan would take the reference out of the soft range. Matching a fast target's
        velocity can need a run-up that leaves it: plan to the target at rest instead (the gaze
        tracker re-targets next tick anyway). If even that leaves it, the joint cannot reach the
        target without overshooting: each leaving joint brakes to rest where it can, at the
        stopping distance its limits allow, kept inside the range."""
        self.target_velocity = np.zeros(self.size)
        self._inp.target_velocity = [0.0] * self.size
        self._moving_target = False
        result = self._ruckig_update()
        if result not in (Result.Working, Result.Finished) or not self._leaves_range():
            return result
        targets = list(self._inp.target_position)
        current = (self._inp.current_position, self._inp.current_velocity, self._inp.current_acceleration)
        for k, (e, lo, hi) in enumerate(zip(self._out.trajectory.position_extrema, self._lo, self._hi)):
            if e.min < lo or e.max > hi:
                q, v, a = current[0][k], current[1][k], current[2][k]
                stop = q + math.copysign(stopping_distance(v, a, self._amax[k], float(self.max_jerk[k])), v or a)
                targets[k] = min(max(stop, lo), hi)
        self.target = np.array(targets)
        self._inp.target_position = targets
        return self._ruckig_update()

    def _leaves_range(self) -> bool:
        extrema = self._out.trajectory.position_extrema
        return any(e.min < lo or e.max > hi for e, lo, hi in zip(extrema, self._lo, self._hi))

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
        self._brake_by_s = self._brake_time() if self.moving else math.inf


def _as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """A slice when the indices are contiguous (cheaper to read and write)."""
    if len(indices) and np.all(np.diff(indices) == 1):
        return slice(int(indices[0]), int(indices[-1]) + 1)
    return indices
