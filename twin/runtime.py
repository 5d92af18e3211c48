"""The twin runtime: behaviour commands -> ruckig references -> position servos in MuJoCo.

Physics runs at the model's timestep (RK4 at 700 Hz); references are planned at ``control_hz``
(100 Hz) and held for the physics steps in between. Each servo gets the reference plus a
model-based feed-forward (velocity, inertia and gravity), as servo drives with feed-forward
gains do, folded into its position setpoint. References always stay inside the joint's soft
range; the setpoint offset is the servo's, not a joint command. A command delay and gear
backlash (sim-to-real randomisation) act on that setpoint on its way to the servo.
"""

from __future__ import annotations

import copy
import heapq
import itertools
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from twin import behaviours as bh
from twin.paths import models_dir
from twin.specs import ActuatorSpec, limits_array, load_specs
from twin.trajectory import JointGroup
from twin.wear import WearLedger

# Actuator families planned together by one ruckig instance.
GROUPS = ("neck", "eye", "lid", "brow", "nose", "lip", "jaw")

# Eye-head coordination (assumptions after REFERENCES.md "Human gaze and head motion"):
# the head takes no part of shifts under 5 deg and 85 % of the part beyond 25 deg, ramping
# in between; the eyes lead the neck by 140 ms at 10 deg falling to 50 ms at 40 deg.
HEAD_SHARE_START_RAD = math.radians(5.0)
HEAD_SHARE_FULL_RAD = math.radians(25.0)
HEAD_SHARE_MAX = 0.85
EYE_LEAD_S = (0.14, 0.05)
EYE_LEAD_RANGE_RAD = (math.radians(10.0), math.radians(40.0))
# The eye plan is renewed when the target strays this far from the plan's expectation.
GAZE_REPLAN_RAD = 1e-4
# Of a neck pitch, the upper (head) joint takes this share and the lower joint the rest.
UPPER_PITCH_SHARE = 0.6
# The backchannel nod: the joint that carries it, its amplitude at intensity 1, its rate.
NOD_JOINT = "neck_upper_pitch"
BACKCHANNEL_NOD_AMPLITUDE_RAD = 0.07
BACKCHANNEL_NOD_HZ = 2.0


def default_model_path() -> Path:
    return models_dir() / "ameca" / "scene.xml"


@dataclass
class Keyframe:
    """Re-target some joints of one layer at time ``t``."""

    t: float
    layer: str  # "base" (posture), "gesture" or "idle" offsets
    targets: dict[int, float]  # actuator index -> value
    min_duration_s: float | None = None


class Twin:
    """The Ameca head twin. Create with :meth:`Twin.create`."""

    def __init__(
        self,
        model: mujoco.MjModel,
        specs: list[ActuatorSpec],
        *,
        rng: np.random.Generator,
        control_hz: float = 100.0,
        log_hz: float | None = 100.0,
        flush_ticks: int = 50,
    ) -> None:
        substeps = round(1.0 / (control_hz * model.opt.timestep))
        if substeps < 1 or abs(substeps * control_hz * model.opt.timestep - 1.0) > 1e-9:
            raise ValueError("control_hz must divide the physics rate")
        self.model = model
        self.data = mujoco.MjData(model)
        self.specs = specs
        self.names = [s.name for s in specs]
        self.index = {name: i for i, name in enumerate(self.names)}
        self.rng = rng
        self.substeps = substeps
        self.dt_tick = substeps * model.opt.timestep
        self.tick = 0
        n = len(specs)
        act_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{s.name}_act")
                   for s in specs]
        joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, s.name) for s in specs]
        if min(act_ids) < 0 or min(joint_ids) < 0:
            raise ValueError("model lacks a joint or actuator named in the specs")
        self._act = _index(act_ids)
        self._qpos = _index([model.jnt_qposadr[j] for j in joint_ids])
        self._dof = _index([model.jnt_dofadr[j] for j in joint_ids])
        lim = limits_array(specs)
        self.limits = lim
        self.soft_lo, self.soft_hi = lim["soft_lo"], lim["soft_hi"]

        # Views into MjData's persistent buffers, made once: the hot loop reads and writes
        # through them instead of re-wrapping MjData fields on every tick.
        d = self.data
        self._v_qpos, self._v_qvel = d.qpos[self._qpos], d.qvel[self._dof]
        self._v_force, self._v_bias = d.actuator_force[self._act], d.qfrc_bias[self._dof]
        if not all(isinstance(i, slice) for i in (self._qpos, self._dof, self._act)):
            raise ValueError("the twin's joints, dofs and actuators must each be contiguous")
        self._v_ctrl = d.ctrl[self._act]

        # Servo model the feed-forward assumes (nominal values, read from the model).
        mujoco.mj_forward(model, self.data)
        dofs = np.asarray([model.jnt_dofadr[j] for j in joint_ids])
        kp = model.actuator_gainprm[act_ids, 0]
        kv = -model.actuator_biasprm[act_ids, 2]
        full_inertia = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, self.data, full_inertia)
        inertia = np.diag(full_inertia)[dofs]
        self._ff_vel = (kv + model.dof_damping[dofs]) / kp
        self._ff_acc = inertia / kp
        self._ff_bias = 1.0 / kp

        # The servo holds, over each tick, the reference at mid-tick (Hermite interpolation
        # between the tick's two ends) plus the feed-forward; that is linear in
        # X = [r0, v0, a0, r1, v1, a1, bias], so the setpoint is one weighted column sum.
        # Holding the mid-tick reference rather than the end's halves the hold error and removes
        # its lag: it cut blink tracking error from 0.79 to 0.10 deg RMS.
        self._servo_x = np.zeros((7, n))
        self._servo_terms = np.zeros((7, n))
        self._ref_state = self._servo_x[3:6]
        self.reference, self.ref_velocity, self.ref_acceleration = self._ref_state
        h = self.dt_tick / 8.0
        fv, fa, fb = self._ff_vel, self._ff_acc, self._ff_bias
        self._servo_gain = np.stack([np.full(n, 0.5), h + 0.5 * fv, fv * h + 0.5 * fa,
                                     np.full(n, 0.5), -h + 0.5 * fv, -fv * h + 0.5 * fa, fb])
        self.reference[:] = np.clip(np.zeros(n), self.soft_lo, self.soft_hi)
        self.data.qpos[self._qpos] = self.reference
        self.data.ctrl[self._act] = self.reference
        mujoco.mj_forward(model, self.data)
        self.groups = []
        for family in GROUPS:
            idx = [i for i, s in enumerate(specs) if s.family == family]
            if idx:
                self.groups.append(JointGroup(
                    family, idx, self.dt_tick, lim["max_velocity"][idx], lim["max_acceleration"][idx],
                    lim["max_jerk"][idx], self.soft_lo[idx], self.soft_hi[idx], self.reference[idx],
                    lim["lo"][idx], lim["hi"][idx]))
        self._group_of = {i: g for g in self.groups for i in g.indices}
        self.layers = {name: np.zeros(n) for name in ("base", "gesture", "idle")}
        self.layers["base"][:] = self.reference

        self._delay: np.ndarray | None = None  # ring buffer of servo setpoints when a delay is set
        self.backlash = np.zeros(n)  # total gear play per actuator (rad)
        self._play_x: np.ndarray | None = None  # setpoint before the gear play, when backlash is set
        self._commands: list[tuple[float, int, bh.Command]] = []
        self._keyframes: list[tuple[float, int, Keyframe]] = []
        self._seq = itertools.count()
        self.events: list[dict] = []
        self._clamped: dict[str, list[str]] = {}
        self.gaze_target: np.ndarray | None = None
        self._eye_prev: np.ndarray | None = None
        self._idle = False
        self._idle_next = {"neck": 0.0, "blink": 0.0}
        self._init_gaze_geometry()

        self.wear = WearLedger([s.rating for s in specs], self.dt_tick)
        self.set_log_hz(log_hz)
        self._flush_ticks = flush_ticks
        self._buf = np.zeros((flush_ticks, 6, n))  # ref, ref_v, ref_a, q, qd, tau per tick
        self._buf_t = np.zeros(flush_ticks)
        self._buf_fill = 0
        self._log_chunks: list[np.ndarray] = []
        self._log_t: list[np.ndarray] = []
        self._sq_err = np.zeros(n)
        self._err_count = 0

    def set_command_delay(self, ticks: int) -> None:
        """Delay every servo setpoint by ``ticks`` control ticks (sim-to-real randomisation)."""
        ticks = int(ticks)
        if ticks < 0:
            raise ValueError(f"command delay must be >= 0 ticks, got {ticks}")
        last = self._v_ctrl if self._play_x is None else self._play_x
        self._delay = None if ticks == 0 else np.tile(np.array(last), (ticks + 1, 1))

    def set_backlash(self, rad) -> None:
        """Gear backlash: ``rad`` of total play (one value, or one per actuator) between the
        servo setpoint and what the joint's servo tracks (sim-to-real randomisation).

        A play operator: the gear output y follows the setpoint x only once |x - y| exceeds
        half the play, y = clip(y, x - b/2, x + b/2) each tick, so after a reversal the joint
        waits until the command has crossed the gap and then trails it by b/2. 0 turns it off."""
        n = len(self.names)
        try:
            b = np.array(rad, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"backlash must be a number or {n} numbers (rad), got {rad!r}") from None
        if b.ndim == 0:
            b = np.full(n, float(b))
        if b.shape != (n,):
            raise ValueError(f"backlash must be one value or {n} (one per actuator), got shape {b.shape}")
        bad = ~(np.isfinite(b) & (b >= 0))
        if bad.any():
            i = int(np.argmax(bad))
            where = "" if np.ndim(rad) == 0 else f" for {self.names[i]}"
            raise ValueError(f"backlash must be finite and >= 0 rad, got {float(b[i])}{where}")
        self.backlash = b
        if not b.any():
            self._play_x = None  # off: the setpoint goes straight to the servos again
            return
        if self._play_x is None:
            # The gear starts engaged where the servo is now: switching it on causes no jump.
            self._play_x = np.array(self._v_ctrl)
        self._play_half = 0.5 * b
        self._play_tmp = np.empty(n)
        # The output stays between its last value and the setpoint, so it never leaves the span
        # the setpoints have covered; clipped to the joint range as well. Joints without play
        # are left unclipped so that they get exactly the setpoint, as without backlash.
        self._play_lo = np.where(b > 0, self.limits["lo"], -np.inf)
        self._play_hi = np.where(b > 0, self.limits["hi"], np.inf)

    # -- construction -----------------------------------------------------------------------

    @classmethod
    def create(
        cls,
        model_path: str | os.PathLike[str] | None = None,
        specs_path: str | os.PathLike[str] | None = None,
        *,
        seed: int = 0,
        model: mujoco.MjModel | None = None,
        physics: str | tuple[float, str] | None = None,
        **kwargs,
    ) -> Twin:
        """``physics``: a preset of :mod:`twin.physics` (``"accurate"``, the model file's own
        step and integrator; ``"fast"``) or a (step_s, integrator) pair; None keeps the model's
        (a model loaded from its file here takes ``AMECA_SIM_PHYSICS`` where set)."""
        if physics is None and model is None:  # a given model keeps its own options
            from twin.physics import default_preset

            physics = default_preset()
        if model is None:
            model = mujoco.MjModel.from_xml_path(str(model_path or default_model_path()))
        elif physics is not None:
            model = copy.copy(model)  # a given model is not changed under its other users
        if physics is not None:
            from twin.physics import configure

            configure(model, physics)
        specs = load_specs(model, specs_path)
        return cls(model, specs, rng=np.random.default_rng(seed), **kwargs)

    # -- read-outs --------------------------------------------------------------------------

    @property
    def time(self) -> float:
        return self.tick * self.dt_tick

    def joint_angles(self) -> np.ndarray:
        return self.data.qpos[self._qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._dof].copy()

    def actuator_forces(self) -> np.ndarray:
        return self.data.actuator_force[self._act].copy()

    def gaze_origin(self) -> np.ndarray:
        return 0.5 * (self.data.site_xpos[self._eye_sites[0]] + self.data.site_xpos[self._eye_sites[1]])

    def gaze_direction(self) -> np.ndarray:
        """Unit vector of the cyclopean gaze: the mean of the two eyes' optical axes."""
        axes = self.data.site_xmat[self._eye_sites][:, [0, 3, 6]]
        direction = axes.sum(axis=0)
        return direction / np.linalg.norm(direction)

    def eye_directions(self) -> np.ndarray:
        return self.data.site_xmat[self._eye_sites][:, [0, 3, 6]].copy()

    def gaze_error_deg(self, target: Iterable[float] | None = None) -> float:
        """Largest angle between either eye's optical axis and the ray from it to ``target``."""
        target = self.gaze_target if target is None else np.asarray(target, dtype=float)
        if target is None:
            raise ValueError("no gaze target")
        errors = []
        for site, axis in zip(self._eye_sites, self.eye_directions()):
            ray = target - self.data.site_xpos[site]
            cos = float(np.dot(axis, ray) / np.linalg.norm(ray))
            errors.append(math.degrees(math.acos(min(1.0, max(-1.0, cos)))))
        return max(errors)

    def tracking_rms_deg(self) -> dict[str, float]:
        """RMS of reference minus achieved angle per joint, over every control tick so far."""
        if not self._err_count:
            return {name: 0.0 for name in self.names}
        rms = np.degrees(np.sqrt(self._sq_err / self._err_count))
        return dict(zip(self.names, rms.tolist()))

    # -- commands ---------------------------------------------------------------------------

    def schedule(self, command: bh.Command, *, relative: bool = False) -> None:
        """Queue a command at its time ``t`` (seconds of twin time, or from now if relative)."""
        bh.validate(command, actuators=frozenset(self.names))
        when = self.time + command.t if relative else command.t
        heapq.heappush(self._commands, (max(when, self.time), next(self._seq), command))

    def schedule_script(self, script: bh.Script) -> None:
        """Queue every command of ``script``, its times counted from now."""
        for command in script.commands:
            self.schedule(command, relative=True)

    def run_script(self, script: bh.Script, seconds: float | None = None) -> None:
        self.schedule_script(script)
        self.run(script.duration_s if seconds is None else seconds)

    def run(self, seconds: float) -> None:
        if not (math.isfinite(seconds) and 0 <= seconds <= bh.MAX_RUN_S):
            raise ValueError(f"seconds must be finite and in [0, {bh.MAX_RUN_S:g}] (a day), got {seconds!r}")
        for _ in range(round(seconds / self.dt_tick)):
            self.step()
        self.flush()

    # -- the control tick -------------------------------------------------------------------

    def step(self) -> None:
        """One control tick: fire due commands, update references, run the physics steps."""
        now = self.time
        while self._commands and self._commands[0][0] <= now + 1e-9:
            self._start(heapq.heappop(self._commands)[2], now)
        if self._idle:
            self._idle_tick(now)
        while self._keyframes and self._keyframes[0][0] <= now + 1e-9:
            self._apply(heapq.heappop(self._keyframes)[2])
        if self.gaze_target is not None:
            self._track_gaze()
        x = self._servo_x
        x[:3] = x[3:6]
        for group in self.groups:
            if group.working or group.moving:
                group.update()
                x[3:6, group.slice] = group.state
        x[6] = self._v_bias
        np.multiply(self._servo_gain, x, out=self._servo_terms)
        setpoint = self._v_ctrl if self._play_x is None else self._play_x
        if self._delay is None:
            self._servo_terms.sum(axis=0, out=setpoint)
        else:  # transport delay: the servo gets the setpoint computed len - 1 ticks ago
            self._delay[self.tick % len(self._delay)] = self._servo_terms.sum(axis=0)
            setpoint[:] = self._delay[(self.tick + 1) % len(self._delay)]
        if self._play_x is not None:
            # Gear play; ctrl itself holds the gear output between ticks (nothing else writes it).
            y, tmp, half = self._v_ctrl, self._play_tmp, self._play_half
            np.maximum(y, np.subtract(setpoint, half, out=tmp), out=y)
            np.minimum(y, np.add(setpoint, half, out=tmp), out=y)
            np.maximum(y, self._play_lo, out=y)
            np.minimum(y, self._play_hi, out=y)
        mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        self.tick += 1
        self._record()

    def _record(self) -> None:
        i, row = self._buf_fill, self._buf[self._buf_fill]
        row[:3] = self._ref_state
        row[3] = self._v_qpos
        row[4] = self._v_qvel
        row[5] = self._v_force
        self._buf_t[i] = self.time
        self._buf_fill += 1
        if self._buf_fill == self._flush_ticks:
            self.flush()

    def flush(self) -> None:
        """Hand buffered samples to the wear ledger, the tracking statistics and the log."""
        n = self._buf_fill
        if not n:
            return
        b = self._buf[:n]
        self.wear.update(b[:, 3], b[:, 4], b[:, 5])
        self._sq_err += ((b[:, 0] - b[:, 3]) ** 2).sum(axis=0)
        self._err_count += n
        if self.log_every:
            first = (self.tick - n) % self.log_every
            rows = slice((self.log_every - first) % self.log_every, n, self.log_every)
            self._log_chunks.append(b[rows].copy())
            self._log_t.append(self._buf_t[:n][rows].copy())
        self._buf_fill = 0

    LOG_FIELDS = ("ref", "ref_v", "ref_a", "q", "qd", "tau")

    def set_log_hz(self, log_hz: float | None) -> None:
        """Log every control tick at 100 Hz, every k-th tick below, or nothing for None / 0."""
        if log_hz is not None and not (math.isfinite(log_hz) and log_hz >= 0):
            raise ValueError(f"log rate must be finite and >= 0, got {log_hz!r}")
        self.log_every = 0 if not log_hz else max(1, round(1.0 / (self.dt_tick * log_hz)))

    def nbytes(self) -> int:
        """Memory held by the log and the wear ledger."""
        return sum(c.nbytes for c in self._log_chunks) + sum(c.nbytes for c in self._log_t) + self.wear.nbytes()

    def log(self) -> dict[str, np.ndarray]:
        """The decimated log: ``t`` (s), and per actuator ``ref``, ``ref_v``, ``ref_a`` (rad,
        rad/s, rad/s^2), ``q``, ``qd`` (achieved), ``tau`` (N m)."""
        self.flush()
        n = len(self.names)
        rows = np.concatenate(self._log_chunks) if self._log_chunks else np.zeros((0, 6, n))
        log = {name: rows[:, k] for k, name in enumerate(self.LOG_FIELDS)}
        log["t"] = np.concatenate(self._log_t) if self._log_t else np.zeros(0)
        return log

    # -- behaviours -------------------------------------------------------------------------

    def _event(self, kind: str, **fields) -> None:
        self.events.append({"t": round(self.time, 6), "event": kind, **fields})

    def _key(self, t: float, layer: str, targets: dict[str, float], min_duration_s=None) -> None:
        frame = Keyframe(t, layer, {self.index[k]: v for k, v in targets.items()}, min_duration_s)
        heapq.heappush(self._keyframes, (t, next(self._seq), frame))

    def _apply(self, frame: Keyframe) -> None:
        layer = self.layers[frame.layer]
        touched: dict[int, JointGroup] = {}
        for i, value in frame.targets.items():
            layer[i] = value
            touched[id(self._group_of[i])] = self._group_of[i]
        for group in touched.values():
            if group.name == "eye" and self.gaze_target is not None:
                continue  # the gaze tracker re-targets the eyes every tick
            self._retarget(group, frame.min_duration_s)

    def _retarget(self, group: JointGroup, min_duration_s=None, velocity=None, wanted=None) -> None:
        idx = group.indices
        if wanted is None:
            wanted = self.layers["base"][idx] + self.layers["gesture"][idx] + self.layers["idle"][idx]
        clamped = group.set_target(wanted, velocity, min_duration_s)
        bad = [self.names[i] for i, c, w in zip(idx, clamped, wanted) if abs(c - w) > 1e-9]
        if bad != self._clamped.get(group.name, []):
            # Logged when the set of clamped joints changes, not on every tick it persists.
            self._event("clamp" if bad else "unclamp", actuators=bad or self._clamped[group.name])
            self._clamped[group.name] = bad

    def _start(self, command: bh.Command, now: float) -> None:
        name = bh.COMMAND_NAMES[type(command)]
        self._event("command", command=name)
        if isinstance(command, bh.GazeAt):
            self._start_gaze(np.asarray(command.point, dtype=float), now)
        elif isinstance(command, bh.Nod):
            self._nod(now, command.amplitude_rad, command.count, command.frequency_hz)
        elif isinstance(command, bh.Backchannel):
            self._backchannel(now, command.kinds, command.intensity)
        elif isinstance(command, bh.Blink):
            self._blink(now, command.duration_s)
        elif isinstance(command, bh.Speak):
            self._speak(now, command.duration_s, command.syllable_rate_hz)
        elif isinstance(command, bh.Idle):
            self._idle = command.enabled
            if not command.enabled:
                self._key(now, "idle", {n: 0.0 for n in self.names if n.startswith("neck")}, 0.8)
        elif isinstance(command, bh.SetJoint):
            if command.actuator.startswith("eye") and self.gaze_target is not None:
                # Stop tracking; the other eye joints hold where tracking left them.
                self.layers["base"][self._eye_group.slice] = self._eye_group.target
                self.gaze_target = None
            self._key(now, "base", {command.actuator: command.target_rad}, command.duration_s)

    def _init_gaze_geometry(self) -> None:
        m = self.model
        self._eye_sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"eye_{s}_gaze")
                           for s in ("left", "right")]
        self._eye_bodies = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"eye_{s}")
                            for s in ("left", "right")]
        self._head_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "head")
        self._v_head_xmat = self.data.xmat[self._head_body]
        self._v_eye_xpos = [self.data.xpos[b] for b in self._eye_bodies]
        self._neck_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "neck_lower_pitch_link")
        self._eye_joints = [self.index[f"eye_{s}_{a}"] for s in ("left", "right") for a in ("yaw", "pitch")]
        self._eye_group = self._group_of[self._eye_joints[0]]
        self._neck_group = self._group_of[self.index["neck_yaw"]]
        self._eye_lo = self._eye_group.soft_lo.tolist()
        self._eye_hi = self._eye_group.soft_hi.tolist()
        self._gaze_fresh = False
        if list(self._eye_group.indices) != self._eye_joints:
            raise ValueError("eye joints must be ordered left yaw, left pitch, right yaw, right pitch")

    def _eye_angles_for(self, target: np.ndarray) -> list[float]:
        """Eye-in-head angles [left yaw, left pitch, right yaw, right pitch] that point both
        eyes at ``target`` from the current head pose."""
        # Scalar math: for two 3-vectors it is several times faster than numpy calls.
        r = self._v_head_xmat.tolist()
        tx, ty, tz = target.tolist()
        angles = []
        for eye in self._v_eye_xpos:
            ex, ey, ez = eye.tolist()
            wx, wy, wz = tx - ex, ty - ey, tz - ez
            vx = r[0] * wx + r[3] * wy + r[6] * wz
            vy = r[1] * wx + r[4] * wy + r[7] * wz
            vz = r[2] * wx + r[5] * wy + r[8] * wz
            angles += (math.atan2(vy, vx), math.atan2(-vz, math.hypot(vx, vy)))
        return angles

    def _track_gaze(self) -> None:
        """Vestibulo-ocular tracking: keep the eyes on the gaze target as the head moves.

        The eye references are re-planned only when the geometric target strays from where
        the last plan expects it (a moving target is followed at its velocity in between).
        Runs every tick, so it works on Python floats: four numbers, no numpy call overhead."""
        group = self._eye_group
        if not (self._neck_group.working or self._neck_group.moving or group.working
                or self._gaze_fresh):
            return  # head still and eyes settled: nothing to compensate
        self._gaze_fresh = False
        # Under tracking the eyes' reference is purely geometric (no gesture or idle layer).
        wanted = self._eye_angles_for(self.gaze_target)
        previous, self._eye_prev = self._eye_prev, wanted
        if previous is None:
            self._retarget(group, wanted=np.array(wanted))
            return
        # Aim one tick ahead: the head pose read here is a tick old when the eyes act on it.
        ahead = [2.0 * w - p for w, p in zip(wanted, previous)]
        elapsed = group.time_s - group.target_time_s
        stray = max(abs(min(max(a, lo), hi) - (t + v * elapsed))
                    for a, lo, hi, t, v in zip(ahead, self._eye_lo, self._eye_hi,
                                               group.target.tolist(), group.target_velocity.tolist()))
        if stray >= GAZE_REPLAN_RAD:
            velocity = [(w - p) / self.dt_tick for w, p in zip(wanted, previous)]
            self._retarget(group, None, np.array(velocity), wanted=np.array(ahead))

    def _start_gaze(self, point: np.ndarray, now: float) -> None:
        self.gaze_target = point
        self._eye_prev = None
        self._gaze_fresh = True
        d = self.data
        base = d.xmat[self._neck_body].reshape(3, 3)
        v = base.T @ (point - self.gaze_origin_neutral())
        yaw = math.atan2(v[1], v[0])
        pitch = math.atan2(-v[2], math.hypot(v[0], v[1]))
        head_yaw, head_pitch = _head_share(yaw), _head_share(pitch)
        to_target = point - self.gaze_origin()
        cos = float(np.dot(self.gaze_direction(), to_target) / np.linalg.norm(to_target))
        amplitude = math.acos(min(1.0, max(-1.0, cos)))
        lo_amp, hi_amp = EYE_LEAD_RANGE_RAD
        share = min(1.0, max(0.0, (amplitude - lo_amp) / (hi_amp - lo_amp)))
        lead = EYE_LEAD_S[0] + (EYE_LEAD_S[1] - EYE_LEAD_S[0]) * share
        self._key(now + lead, "base", {
            "neck_yaw": head_yaw,
            "neck_upper_pitch": UPPER_PITCH_SHARE * head_pitch,
            "neck_lower_pitch": (1.0 - UPPER_PITCH_SHARE) * head_pitch,
            "neck_upper_roll": 0.0, "neck_lower_roll": 0.0})
        self._event("gaze_at", point=[round(float(x), 4) for x in point], eye_lead_s=round(lead, 3))

    def gaze_origin_neutral(self) -> np.ndarray:
        """Where the cyclopean eye sits with the neck at zero: the base for head-share planning."""
        if not hasattr(self, "_origin0"):
            scratch = mujoco.MjData(self.model)
            mujoco.mj_kinematics(self.model, scratch)
            self._origin0 = 0.5 * (scratch.site_xpos[self._eye_sites[0]] + scratch.site_xpos[self._eye_sites[1]])
        return self._origin0

    def _nod(self, now: float, amplitude: float, count: int, frequency: float) -> None:
        half = 0.5 / frequency
        for k in range(count):
            t = now + k / frequency
            self._key(t, "gesture", {NOD_JOINT: amplitude}, half)
            self._key(t + half, "gesture", {NOD_JOINT: -0.2 * amplitude}, half)
        self._key(now + count / frequency, "gesture", {NOD_JOINT: 0.0}, half)

    def _backchannel(self, now: float, kinds: tuple[str, ...], intensity: float) -> None:
        if "nod" in kinds:
            self._nod(now, BACKCHANNEL_NOD_AMPLITUDE_RAD * intensity, 1, BACKCHANNEL_NOD_HZ)
        if "brow_raise" in kinds:
            raise_ = {"brow_inner_left": -0.14, "brow_inner_right": -0.14,
                      "brow_outer_left": -0.10, "brow_outer_right": -0.10}
            self._key(now, "gesture", {k: v * intensity for k, v in raise_.items()}, 0.15)
            self._key(now + 0.55, "gesture", dict.fromkeys(raise_, 0.0), 0.3)
        if "smile" in kinds:
            smile = {"lip_corner_left_raise": 0.22, "lip_corner_right_raise": 0.22,
                     "lip_corner_left_stretch": 0.12, "lip_corner_right_stretch": 0.12,
                     "lid_lower_left": 0.12, "lid_lower_right": 0.12}
            self._key(now, "gesture", {k: v * intensity for k, v in smile.items()}, 0.25)
            self._key(now + 0.9, "gesture", dict.fromkeys(smile, 0.0), 0.35)

    def _blink(self, now: float, duration: float) -> None:
        closed = {"lid_upper_left": 0.85, "lid_upper_right": 0.85,
                  "lid_lower_left": 0.25, "lid_lower_right": 0.25}
        close_s = 0.3 * duration
        self._key(now, "gesture", closed, close_s)
        self._key(now + close_s, "gesture", dict.fromkeys(closed, 0.0), duration - close_s)

    def _speak(self, now: float, duration: float, rate: float) -> None:
        """Mouth motion: one jaw opening per syllable, with varied lip shapes (seeded)."""
        t, end = now, now + duration
        rng = self.rng
        while t < end - 0.05:
            syllable = min(float(rng.uniform(0.7, 1.3)) / rate, end - t)
            shape = {
                "jaw_pitch": float(rng.uniform(0.05, 0.18)),
                "lip_upper_center": float(rng.uniform(-0.12, 0.02)),
                "lip_lower_center": float(rng.uniform(-0.1, 0.05)),
                "lip_corner_left_stretch": (s := float(rng.uniform(-0.05, 0.1))),
                "lip_corner_right_stretch": s,
                "lip_pucker_upper": (p := float(rng.uniform(-0.02, 0.12))),
                "lip_pucker_lower": p,
            }
            self._key(t, "gesture", shape, 0.45 * syllable)
            self._key(t + 0.5 * syllable, "gesture", {"jaw_pitch": 0.02}, 0.45 * syllable)
            t += syllable
        rest = {k: 0.0 for k in ("jaw_pitch", "lip_upper_center", "lip_lower_center",
                                 "lip_corner_left_stretch", "lip_corner_right_stretch",
                                 "lip_pucker_upper", "lip_pucker_lower")}
        self._key(end, "gesture", rest, 0.2)

    def _idle_tick(self, now: float) -> None:
        """Idle micro-motion: slow small neck drifts every 1.5-4 s and blinks every 2.5-5 s
        (about 15 per minute, the human resting rate; assumption)."""
        rng = self.rng
        if now >= self._idle_next["neck"]:
            drift = {"neck_yaw": float(rng.normal(0, 0.02)), "neck_upper_pitch": float(rng.normal(0, 0.015)),
                     "neck_upper_roll": float(rng.normal(0, 0.012))}
            self._key(now, "idle", drift, float(rng.uniform(1.0, 1.8)))
            self._idle_next["neck"] = now + float(rng.uniform(1.5, 4.0))
        if now >= self._idle_next["blink"]:
            if self._idle_next["blink"] > 0:
                self._blink(now, 0.25)
            self._idle_next["blink"] = now + float(rng.uniform(2.5, 5.0))


def _head_share(angle: float) -> float:
    a = abs(angle)
    ramp = min(1.0, max(0.0, (a - HEAD_SHARE_START_RAD) / (HEAD_SHARE_FULL_RAD - HEAD_SHARE_START_RAD)))
    return math.copysign(HEAD_SHARE_MAX * ramp * (a - HEAD_SHARE_START_RAD), angle) if ramp else 0.0


def _index(ids: list[int]) -> slice | np.ndarray:
    ids = np.asarray(ids, dtype=int)
    if np.all(np.diff(ids) == 1):
        return slice(int(ids[0]), int(ids[-1]) + 1)
    return ids
