"""Sim-to-real plumbing: command streams and joint logs in a plain format, system identification
of the twin's actuator parameters from a log, and the randomised heads of the transfer test.

Log format (CSV, UTF-8, one row per sample and actuator, header required)::

    time_s,actuator,target_rad,measured_rad
    0.000,neck_upper_pitch,0.0,0.0
    0.010,neck_upper_pitch,0.0021,0.0003
    ...

``target_rad`` is the position setpoint sent to the servo at ``time_s`` (held until the next
sample); ``measured_rad`` the joint angle read back at ``time_s`` (left empty in an exported
command stream). Samples of one actuator are in increasing time at a constant rate. Anything
else (missing columns, non-numbers, NaN, angles beyond ``MAX_ANGLE_RAD``, unknown actuator, times
going backwards or unevenly spaced, a binary file) is a ``LogFormatError`` naming the file and
line. ``LoggingTwin`` records such a log from the twin (``twin run --log-csv``).

``identify`` fits, for one actuator, the servo gain (the position gain kp and its velocity gain
kv, as one scale factor), the joint damping, the Coulomb friction (MuJoCo frictionloss) and the
command delay, so that the twin's physics fed the logged setpoints reproduces the measured
angles (``scipy.optimize.least_squares``; the delay as a continuous shift of the held setpoint
stream). The other actuators in the log get their own logged setpoints; the rest hold still.
A fit is *identified* only if no parameter sits on a bound that is not physical, every parameter
is determined to ``IDENTIFIED_RELATIVE_SE`` (or its stated resolution), and the residual comes
down to ``RESIDUAL_FACTOR`` x the log's noise floor; otherwise it says why.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np

from twin.atomic import atomic_write_json, atomic_write_text
from twin.behaviours import MAX_RUN_S, parse_script
from twin.runtime import Twin, default_model_path

HEADER = ("time_s", "actuator", "target_rad", "measured_rad")

# --- Physical-sense bounds (assumptions; a value outside is a unit error or a corrupt file) --------
# Every head joint turns less than half a turn; an angle beyond is degrees logged as radians or junk.
MAX_ANGLE_RAD = math.pi
# A servo log is sampled between 1 Hz and 10 kHz.
SAMPLE_INTERVAL_S = (1e-4, 1.0)
# A fit replays its log ~30-60 times (about 3 s per replayed minute per evaluation on one core):
# longer logs are cut by the user, not left running for hours.
MAX_FIT_LOG_S = 600.0
# A servo's gain within 20x of the model's either way; beyond it is another servo, not a tolerance.
GAIN_SCALE_BOUNDS = (0.05, 20.0)
# Joint damping up to 50x the model's (its nominal values span 5e-4 to 0.5 N m s/rad).
DAMPING_MAX_SCALE = 50.0
# Coulomb friction below the rated torque: above it the servo could not move the joint.
FRICTION_MAX_SHARE = 1.0
# A transport delay beyond 200 ms is a broken link, not a servo property.
MAX_DELAY_S = 0.2
# Encoder noise (SD) beyond 10 mrad (0.6 deg) is a broken sensor.
MAX_SENSOR_NOISE_RAD = 0.01
# Gear play beyond 0.05 rad (3 deg) is a broken gearbox.
MAX_BACKLASH_RAD = 0.05
# Joint inertia (armature) within 20x of the model's; zero armature is not a servo.
ARMATURE_SCALE_BOUNDS = (0.05, 20.0)
# The twin's control tick (Twin's default 100 Hz): a known delay is a whole number of ticks.
CONTROL_TICK_S = 0.01
# A --log-csv log keeps every tick of every actuator in memory: at most an hour (11.5 M rows, ~500 MB).
MAX_CSV_LOG_S = 3600.0

# --- When a fit counts as identified (assumptions) --------------------------------------------------
# Each parameter's standard error (from the fit's Jacobian and residual) at most 10 % of its value...
IDENTIFIED_RELATIVE_SE = 0.10
# ... or, for a value near zero, below its resolution: damping 5 % of the model's, friction 0.5 % of
# the rated torque, delay 2 ms (a fifth of a 100 Hz control tick).
RESOLUTION = {"damping": 0.05, "friction": 0.005, "delay_s": 0.002}  # damping x nominal, friction x rated
# The residual RMS may be at most 5x the noise floor; more means the model does not explain the log.
RESIDUAL_FACTOR = 5.0
# The noise floor is at least 1e-4 rad: about the quantisation of a 14-bit encoder (2 pi / 2^14 / sqrt 12).
NOISE_FLOOR_MIN_RAD = 1e-4
# A parameter within 1 % of its search range from a non-physical bound is "on the bound".
ON_BOUND_SHARE = 0.01
# A setpoint that spans less than 10 noise SDs does not excite the joint: no fit is tried.
MIN_EXCITATION_FACTOR = 10.0


class LogFormatError(ValueError):
    """A command stream or joint log that does not follow the documented format."""


class UnstableSimulation(RuntimeError):
    """The physics went unstable (non-finite state, or MuJoCo's bad qacc / qpos / ctrl warnings)."""


@dataclass(frozen=True)
class ActuatorParams:
    gain_scale: float = 1.0  # x the model's kp and kv
    damping: float = 0.5  # N m s / rad (joint damping)
    friction: float = 0.0  # N m (MuJoCo frictionloss)
    delay_s: float = 0.0  # command transport delay


@dataclass
class JointLog:
    actuator: str
    time_s: np.ndarray
    target_rad: np.ndarray
    measured_rad: np.ndarray | None

    @property
    def dt_s(self) -> float:
        return float(self.time_s[1] - self.time_s[0])


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def read_text(path: str | Path, what: str) -> str:
    """A user's text file (UTF-8, a byte-order mark allowed); ValueError naming the file if it is
    missing, binary or not UTF-8."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise ValueError(f"{path}: cannot read the {what} ({error.strerror})") from None
    if b"\x00" in raw:
        raise ValueError(f"{path}: a binary file, not a {what} (expected UTF-8 text)")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise ValueError(f"{path}: not UTF-8 text (byte {error.start}); the {what} must be UTF-8") from None


# --- The log format ----------------------------------------------------------------------------------


def write_log(path: str | Path, logs: list[JointLog]) -> Path:
    """Writes logs (command streams when ``measured_rad`` is None) in the format above, atomically."""
    lines = [",".join(HEADER)]
    for log in logs:
        values = [np.asarray(log.time_s), np.asarray(log.target_rad)]
        values += [np.asarray(log.measured_rad)] if log.measured_rad is not None else []
        if not all(np.isfinite(v).all() for v in values):
            raise ValueError(f"{path}: {log.actuator}: non-finite value in the log; nothing written")
        for k, t in enumerate(log.time_s):
            measured = "" if log.measured_rad is None else f"{log.measured_rad[k]:.9g}"
            lines.append(f"{t:.6f},{log.actuator},{log.target_rad[k]:.9g},{measured}")
    return atomic_write_text(Path(path), "\n".join(lines) + "\n")


def read_log(path: str | Path, actuators: set[str] | None = None) -> dict[str, JointLog]:
    """Reads a log; ``actuators`` (the twin's names) to refuse unknown ones."""
    path = Path(path)
    try:
        text = read_text(path, "CSV log")
    except ValueError as error:
        raise LogFormatError(str(error)) from None
    rows: dict[str, list[tuple[float, float, float | None]]] = {}
    reader = csv.reader(io.StringIO(text, newline=""))
    line = 1
    try:
        header = next(reader, None)
        if header is None or [h.strip() for h in header] != list(HEADER):
            raise LogFormatError(f"{path}: line 1: header must be {','.join(HEADER)}, got {header}")
        for line, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != len(HEADER):
                raise LogFormatError(f"{path}: line {line}: expected {len(HEADER)} fields, got {len(row)}")
            name = row[1].strip()
            if actuators is not None and name not in actuators:
                raise LogFormatError(f"{path}: line {line}: unknown actuator {name!r}")
            try:
                t, target = float(row[0]), float(row[2])
                measured = float(row[3]) if row[3].strip() else None
            except ValueError:
                raise LogFormatError(f"{path}: line {line}: time, target and measured must be numbers") from None
            fields = (("time_s", t), ("target_rad", target)) + ((("measured_rad", measured),) if measured is not None
                                                                else ())
            for field, value in fields:
                if not math.isfinite(value):
                    raise LogFormatError(f"{path}: line {line}: {field}: non-finite value {row[HEADER.index(field)]!r}")
                if field != "time_s" and abs(value) > MAX_ANGLE_RAD:
                    raise LogFormatError(f"{path}: line {line}: {field} {value:g} is beyond ±{MAX_ANGLE_RAD:.4g} rad "
                                         "(no head joint turns half a turn: degrees, or a corrupt value?)")
            series = rows.setdefault(name, [])
            if series and t <= series[-1][0]:
                raise LogFormatError(f"{path}: line {line}: time {t} does not increase for {name}")
            series.append((t, target, measured))
    except csv.Error as error:
        raise LogFormatError(f"{path}: line {line}: not CSV ({error})") from None
    if not rows:
        raise LogFormatError(f"{path}: no samples")
    out = {}
    for name, series in rows.items():
        a = np.array([(t, x, np.nan if m is None else m) for t, x, m in series], float)
        if len(a) < 3:
            raise LogFormatError(f"{path}: {name} has fewer than 3 samples")
        steps = np.diff(a[:, 0])
        if np.max(np.abs(steps - steps[0])) > 1e-6 + 1e-3 * steps[0]:
            raise LogFormatError(f"{path}: {name}: samples are not evenly spaced in time")
        lo, hi = SAMPLE_INTERVAL_S
        if not lo <= steps[0] <= hi:
            raise LogFormatError(f"{path}: {name}: time_s: samples {steps[0]:g} s apart; a servo log is sampled "
                                 f"every {lo:g} to {hi:g} s")
        if a[-1, 0] - a[0, 0] > MAX_RUN_S:
            raise LogFormatError(f"{path}: {name}: time_s: the log spans {a[-1, 0] - a[0, 0]:g} s, "
                                 f"more than a day ({MAX_RUN_S:g} s)")
        has = ~np.isnan(a[:, 2])
        if has.any() and not has.all():
            raise LogFormatError(f"{path}: {name}: measured_rad is missing on some rows")
        out[name] = JointLog(name, a[:, 0], a[:, 1], a[:, 2] if has.all() else None)
    return out


# --- MuJoCo's instability warnings -------------------------------------------------------------------

_UNSTABLE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                      mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADCTRL)


@contextlib.contextmanager
def captured_mujoco_warnings():
    """MuJoCo's warning texts collected into a list instead of printed (restored on exit), so
    that an unstable simulation becomes one error line rather than hundreds of warnings."""
    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda text: messages.append(str(text).strip()))
    try:
        yield messages
    finally:
        mujoco.set_mju_user_warning(previous)


def check_stable(data: mujoco.MjData, what: str) -> None:
    """Raises ``UnstableSimulation`` if ``data`` holds a non-finite state or MuJoCo counted a
    bad qacc / qpos / qvel / ctrl since its last reset."""
    counts = {w.name: int(data.warning[int(w)].number) for w in _UNSTABLE_WARNINGS}
    bad = {k: v for k, v in counts.items() if v}
    if bad or not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
        detail = ", ".join(f"{k.removeprefix('mjWARN_')} x{v}" for k, v in bad.items()) or "non-finite state"
        raise UnstableSimulation(f"{what}: the simulation went unstable ({detail} at t = {data.time:.3f} s)")


# --- Replay and identification -----------------------------------------------------------------------


class ReplaySim:
    """The twin's physics for one actuator fed a setpoint stream (no planner: the log's setpoints
    are what the servo saw). ``others``: logs of further actuators with the same sample times,
    fed their own setpoints at the model's nominal parameters; every other joint holds still."""

    def __init__(self, actuator: str, model_path: str | Path | None = None,
                 others: dict[str, JointLog] | None = None):
        from twin.physics import configure, default_preset
        from twin.specs import load_specs

        self.model = mujoco.MjModel.from_xml_path(str(model_path or default_model_path()))
        if default_preset() is not None:  # the replay runs the physics the twin runs
            configure(self.model, default_preset())
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.actuator = actuator
        self.act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{actuator}_act")
        joint = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, actuator)
        if self.act < 0 or joint < 0:
            raise ValueError(f"the twin has no actuator {actuator!r}")
        self.qpos, self.dof = m.jnt_qposadr[joint], m.jnt_dofadr[joint]
        self.kp0 = float(m.actuator_gainprm[self.act, 0])
        self.kv0 = float(-m.actuator_biasprm[self.act, 2])
        self.nominal = ActuatorParams(1.0, float(m.dof_damping[self.dof]), float(m.dof_frictionloss[self.dof]), 0.0)
        ratings = {s.name: s.rating.rated_torque_nm for s in load_specs(m)}
        self.rated_torque_nm = float(ratings.get(actuator, 1.0))
        self.others = {k: v for k, v in (others or {}).items() if k != actuator}
        # Every joint with a position servo, to hold the ones the log does not drive.
        self._servos = []
        for a in range(m.nu):
            j = m.actuator_trnid[a, 0]
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_biasprm[a, 1] < 0:
                self._servos.append((a, m.jnt_qposadr[j], m.jnt_dofadr[j], float(m.actuator_gainprm[a, 0])))

    def fed(self, log: JointLog) -> list[tuple[int, int, JointLog]]:
        """(actuator id, qpos address, log) of every actuator the replay feeds, this one first."""
        m, fed = self.model, [(self.act, self.qpos, log)]
        for name, other in sorted(self.others.items()):
            a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}_act")
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if a >= 0 and j >= 0 and len(other.time_s) == len(log.time_s) and np.allclose(other.time_s, log.time_s):
                fed.append((a, m.jnt_qposadr[j], other))
        return fed

    def simulate(self, log: JointLog, params: ActuatorParams) -> np.ndarray:
        """Measured angle at each log sample, had the joint these parameters. Raises
        ``UnstableSimulation`` if the physics blows up."""
        m, d = self.model, self.data
        kp, kv = self.kp0 * params.gain_scale, self.kv0 * params.gain_scale
        m.actuator_gainprm[self.act, 0] = kp
        m.actuator_biasprm[self.act, 1:3] = (-kp, -kv)
        m.dof_damping[self.dof] = max(params.damping, 0.0)
        m.dof_frictionloss[self.dof] = max(params.friction, 0.0)
        mujoco.mj_resetData(m, d)
        fed = self.fed(log)
        for _, qadr, series in fed:  # start where the joints were measured, at rest
            d.qpos[qadr] = series.measured_rad[0] if series.measured_rad is not None else series.target_rad[0]
        mujoco.mj_forward(m, d)
        driven = {a for a, _, _ in fed}
        for a, qadr, dof, gain in self._servos:  # the others hold where they are, gravity compensated
            if a not in driven:
                d.ctrl[a] = d.qpos[qadr] + d.qfrc_bias[dof] / gain
        dt = m.opt.timestep
        t0 = float(log.time_s[0])
        steps = int(math.floor((float(log.time_s[-1]) - t0) / dt + 1e-6)) + 1
        phys_t = t0 + np.arange(steps) * dt
        # The setpoint a servo holds at each physics step (zero-order hold of the samples), then
        # shifted by the delay with linear interpolation between physics steps, so that the
        # residual is continuous in the delay.
        held = np.searchsorted(log.time_s, phys_t + 1e-9, side="right") - 1
        targets = np.stack([series.target_rad for _, _, series in fed])[:, held]
        shift = params.delay_s / dt
        pos = np.clip(np.arange(steps) - shift, 0.0, steps - 1)
        lo = np.floor(pos).astype(int)
        frac = pos - lo
        hi = np.minimum(lo + 1, steps - 1)
        setpoints = (1.0 - frac) * targets[:, lo] + frac * targets[:, hi]
        ids = np.array([a for a, _, _ in fed])
        angle = np.empty(steps)
        qadr = self.qpos
        for i in range(steps):
            angle[i] = d.qpos[qadr]
            d.ctrl[ids] = setpoints[:, i]
            mujoco.mj_step(m, d)
            if i % 50 == 49 and (d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
                                 or d.warning[mujoco.mjtWarning.mjWARN_BADCTRL].number):
                break  # unstable: stop stepping a blown-up model
        check_stable(d, f"replay of {self.actuator}")
        if not np.isfinite(angle).all():
            raise UnstableSimulation(f"replay of {self.actuator}: the simulation went unstable (non-finite angle)")
        return np.interp(log.time_s, phys_t, angle)


def noise_floor_rad(measured: np.ndarray) -> float:
    """The encoder noise SD of a measured series, from the median absolute fourth difference
    (white noise gives it a variance of 70 sigma^2; the motion of a servo, smooth to its jerk,
    hardly any), and at least ``NOISE_FLOOR_MIN_RAD``."""
    d4 = np.diff(measured, 4)
    if d4.size < 3:
        return NOISE_FLOOR_MIN_RAD
    mad = float(np.median(np.abs(d4 - np.median(d4))))
    return max(1.4826 * mad / math.sqrt(70.0), NOISE_FLOOR_MIN_RAD)


def identify(log: JointLog, model_path: str | Path | None = None, initial: ActuatorParams | None = None,
             others: dict[str, JointLog] | None = None) -> dict:
    """Fit ``ActuatorParams`` so the twin reproduces ``log``'s measured angles. Returns
    ``identified`` (bool) and ``reasons`` (why not); the fit under ``params`` when identified, else
    under ``unidentified_fit``; each parameter's standard error, the nominal values, the residual
    RMS and the noise floor. ``others``: further actuators' logs, replayed alongside."""
    from scipy.optimize import least_squares

    if log.measured_rad is None:
        raise LogFormatError(f"{log.actuator}: the log has no measured_rad column values; nothing to fit")
    span = float(log.time_s[-1] - log.time_s[0])
    if span > MAX_FIT_LOG_S:
        raise LogFormatError(f"{log.actuator}: time_s: {span:.0f} s of log; a fit takes at most {MAX_FIT_LOG_S:g} s "
                             "(cut the log to the excitation)")
    sim = ReplaySim(log.actuator, model_path, others)
    floor = noise_floor_rad(log.measured_rad)
    span_rad = float(np.ptp(log.target_rad))
    if span_rad < MIN_EXCITATION_FACTOR * floor:
        return {"actuator": log.actuator, "identified": False,
                "reasons": [f"the log does not excite {log.actuator}: its setpoint spans {span_rad:.2g} rad, under "
                            f"{MIN_EXCITATION_FACTOR:g}x the noise floor {floor:.2g} rad (no fit tried)"],
                "unidentified_fit": None, "nominal": asdict(sim.nominal), "noise_floor_rad": floor,
                "setpoint_span_rad": span_rad, "samples": len(log.time_s), "duration_s": span}
    # Scaled unknowns: log gain, damping / nominal, friction / (5 % of rated), delay / 10 ms.
    d_ref = max(sim.nominal.damping, 0.01 * sim.kv0, 1e-6)
    f_ref = 0.05 * sim.rated_torque_nm
    t_ref = 0.01
    lower = np.array([math.log(GAIN_SCALE_BOUNDS[0]), 0.0, 0.0, 0.0])
    upper = np.array([math.log(GAIN_SCALE_BOUNDS[1]), DAMPING_MAX_SCALE,
                      FRICTION_MAX_SHARE * sim.rated_torque_nm / f_ref, MAX_DELAY_S / t_ref])

    def unpack(x) -> ActuatorParams:
        return ActuatorParams(math.exp(x[0]), float(x[1]) * d_ref, float(x[2]) * f_ref, float(x[3]) * t_ref)

    measured = log.measured_rad
    penalty = np.full(len(measured), 10.0)  # an unstable trial point: far worse than any real fit

    def residual(x):
        try:
            return sim.simulate(log, unpack(x)) - measured
        except UnstableSimulation:
            return penalty

    start = initial or ActuatorParams(1.0, sim.nominal.damping, 0.01 * sim.rated_torque_nm, 0.005)
    x0 = np.array([math.log(max(start.gain_scale, 1e-12)), start.damping / d_ref, start.friction / f_ref,
                   start.delay_s / t_ref])
    margin = 1e-3 * (upper - lower)
    x0 = np.clip(x0, lower + margin, upper - margin)
    with captured_mujoco_warnings():
        fit = least_squares(residual, x0, bounds=(lower, upper), x_scale=[0.3, 0.3, 0.3, 0.5],
                            diff_step=[1e-3, 1e-3, 1e-3, 1e-3])
        params = unpack(fit.x)
        fitted = sim.simulate(log, params)  # the fit itself must be a stable simulation
    res = fitted - measured
    n, p = len(res), 4
    rms = float(np.sqrt(np.mean(res ** 2)))

    # Standard errors from the Jacobian at the fit (scaled units), then in parameter units.
    jtj = fit.jac.T @ fit.jac
    sigma2 = float(res @ res) / max(n - p, 1)
    se = np.full(p, math.inf)
    if np.isfinite(jtj).all() and np.linalg.cond(jtj) < 1e12:
        se = np.sqrt(np.maximum(np.diag(np.linalg.inv(jtj)) * sigma2, 0.0))
    se_params = {"gain_scale": float(se[0] * params.gain_scale), "damping": float(se[1] * d_ref),
                 "friction": float(se[2] * f_ref), "delay_s": float(se[3] * t_ref)}
    resolution = {"gain_scale": 0.0, "damping": RESOLUTION["damping"] * sim.nominal.damping,
                  "friction": RESOLUTION["friction"] * sim.rated_torque_nm, "delay_s": RESOLUTION["delay_s"]}

    reasons = []
    if not fit.success:
        reasons.append(f"the optimiser did not converge ({fit.message})")
    names = ("gain_scale", "damping", "friction", "delay_s")
    width = upper - lower
    for k, name in enumerate(names):
        value = asdict(params)[name]
        # Zero damping, friction and delay are physical; every other bound is the search range's edge.
        at_lower = k == 0 and fit.x[k] - lower[k] < ON_BOUND_SHARE * width[k]
        at_upper = upper[k] - fit.x[k] < ON_BOUND_SHARE * width[k]
        if at_lower or at_upper:
            bound = unpack(lower if at_lower else upper)
            reasons.append(f"{name} {value:.4g} sits on its bound {asdict(bound)[name]:.4g}")
        elif not se_params[name] <= max(IDENTIFIED_RELATIVE_SE * abs(value), resolution[name]):
            reasons.append(f"{name} is not determined by the log (standard error {se_params[name]:.3g})")
    if rms > RESIDUAL_FACTOR * floor:
        reasons.append(f"the residual {rms:.3g} rad is {rms / floor:.0f}x the noise floor {floor:.2g} rad: "
                       "the model does not reproduce the log")
    result = {"actuator": log.actuator, "identified": not reasons, "reasons": reasons,
              "params" if not reasons else "unidentified_fit": asdict(params),
              "standard_error": se_params, "resolution": resolution, "nominal": asdict(sim.nominal),
              "bounds": {"gain_scale": list(GAIN_SCALE_BOUNDS),
                         "damping": [0.0, DAMPING_MAX_SCALE * d_ref],
                         "friction": [0.0, FRICTION_MAX_SHARE * sim.rated_torque_nm], "delay_s": [0.0, MAX_DELAY_S]},
              "residual_rms_rad": rms, "residual_rms_deg": math.degrees(rms), "noise_floor_rad": floor,
              "setpoint_span_rad": span_rad, "evaluations": int(fit.nfev), "samples": n, "duration_s": span,
              "replayed_with": [s.actuator for _, _, s in sim.fed(log)[1:]]}
    return result


def identify_log(path: str | Path, actuator: str | None = None, out: str | Path | None = None,
                 truth: HeadParams | None = None) -> dict[str, dict]:
    """Fit gain, damping, friction and delay per actuator of a joint log (``read_log`` format): every
    actuator in the log, or only ``actuator``; with ``out``, the fits also go to ``out/sysid.json``
    (refused if it exists). ``truth`` (``load_twin_params``, the head the log was made on): recorded
    as ``truth`` and ``error`` (fit - truth) beside each fit. A malformed log, an unknown actuator or
    one without samples raises ``LogFormatError``; an unstable replay ``UnstableSimulation``."""
    from twin.specs import load_specs

    target = Path(out) / "sysid.json" if out is not None else None
    if target is not None and target.exists():
        raise ValueError(f"{target} exists: a finished fit is never overwritten; pick another --out")
    names = {s.name for s in load_specs(mujoco.MjModel.from_xml_path(str(default_model_path())))}
    logs = read_log(path, names)
    chosen = [actuator] if actuator else sorted(logs)
    missing = [a for a in chosen if a not in logs]
    if missing:
        raise LogFormatError(f"{path}: no samples for {missing}")
    for name in chosen:
        if logs[name].measured_rad is None:
            raise LogFormatError(f"{path}: {name}: the log has no measured_rad column values; nothing to fit")
        span = float(logs[name].time_s[-1] - logs[name].time_s[0])
        if span > MAX_FIT_LOG_S:
            raise LogFormatError(f"{path}: {name}: time_s: {span:.0f} s of log; a fit takes at most "
                                 f"{MAX_FIT_LOG_S:g} s (cut the log to the excitation)")
    fits = {}
    for name in chosen:
        fit = identify(logs[name], others={k: v for k, v in logs.items() if k != name})
        if truth is not None:
            nominal = fit["nominal"]
            true = asdict(truth.actuators.get(name) or ActuatorParams(1.0, nominal["damping"], nominal["friction"],
                                                                      truth.delay_s))
            got = fit.get("params") or fit["unidentified_fit"]
            fit["truth"] = true
            fit["error"] = {k: got[k] - true[k] for k in true} if got else None
        fits[name] = fit
    if target is not None:
        atomic_write_json(target, fits, indent=2)
    return fits


# --- Known parameters for the twin (``twin run --params``) --------------------------------------------


def read_json_object(path: str | Path, what: str, shape: str) -> dict:
    """A user's JSON settings file as a dict; ValueError naming the file if it is unreadable, binary,
    not JSON or not an object (``what``: e.g. "ranges"; ``shape``: what its entries look like)."""
    text = read_text(path, f"JSON {what} file")
    try:
        raw = json.loads(text)
    except ValueError as error:
        raise ValueError(f"{path}: not a readable JSON {what} file ({error})") from None
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: expected an object of {shape}")
    return raw


def _checked(path, field: str, value, lo: float, hi: float, unit: str = "", why: str = "") -> float:
    if not _is_number(value) or not math.isfinite(value):
        raise ValueError(f"{path}: {field} must be a finite number, got {value!r}")
    if not lo <= value <= hi:
        raise ValueError(f"{path}: {field} must be in [{lo:g}, {hi:g}]{unit}{why}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class HeadParams:
    """Known values for the twin's head (``twin run --params``): per actuator ``ActuatorParams``
    (each carrying the head's one delay), the command delay, and the encoder noise SD added to
    the measured angles of a ``--log-csv`` log."""

    actuators: dict
    delay_s: float = 0.0
    sensor_noise_rad: float = 0.0

    def as_json(self) -> dict:
        return {"delay_s": self.delay_s, "sensor_noise_rad": self.sensor_noise_rad,
                "actuators": {k: {f: v for f, v in asdict(p).items() if f != "delay_s"}
                              for k, p in self.actuators.items()}}


HEAD_PARAMS_SHAPE = ('{"delay_s": s, "sensor_noise_rad": rad, '
                     '"actuators": {name: {"gain_scale": x, "damping": N m s/rad, "friction": N m}}}')


def load_twin_params(path: str | Path) -> HeadParams:
    """Known head parameters from a JSON file::

        {"delay_s": 0.02, "sensor_noise_rad": 0.0005,
         "actuators": {"neck_upper_pitch": {"gain_scale": 0.8, "damping": 0.7, "friction": 0.1}}}

    What an entry leaves out stays nominal; one command delay for the whole head, a multiple of
    the twin's control tick. ValueError naming the file and the field."""
    from twin.specs import load_specs

    model = mujoco.MjModel.from_xml_path(str(default_model_path()))
    specs = {s.name: s for s in load_specs(model)}
    raw = read_json_object(path, "parameters", HEAD_PARAMS_SHAPE)
    unknown = set(raw) - {"delay_s", "sensor_noise_rad", "actuators"}
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}; use delay_s, sensor_noise_rad, actuators")
    delay = _checked(path, "delay_s", raw.get("delay_s", 0.0), 0.0, MAX_DELAY_S, " s",
                     " (a longer delay is a broken link)")
    tick = CONTROL_TICK_S
    if abs(delay / tick - round(delay / tick)) > 1e-6:
        raise ValueError(f"{path}: delay_s must be a multiple of the twin's {tick:g} s control tick, got {delay!r}")
    noise = _checked(path, "sensor_noise_rad", raw.get("sensor_noise_rad", 0.0), 0.0, MAX_SENSOR_NOISE_RAD,
                     " rad", " (more is a broken encoder)")
    entries = raw.get("actuators", {})
    if not isinstance(entries, dict):
        raise ValueError(f"{path}: actuators must be an object of name: {{gain_scale, damping, friction}}")
    out = {}
    for name, entry in entries.items():
        if name not in specs:
            raise ValueError(f"{path}: actuators: unknown actuator {name!r}")
        if not isinstance(entry, dict):
            raise ValueError(f"{path}: actuators.{name} must be an object of gain_scale, damping, friction")
        bad = set(entry) - {"gain_scale", "damping", "friction"}
        if bad:
            raise ValueError(f"{path}: actuators.{name}: unknown fields {sorted(bad)}; use gain_scale, damping, "
                             "friction (the delay is one for the head: delay_s at the top)")
        dof = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]
        damping0, rated = float(model.dof_damping[dof]), specs[name].rating.rated_torque_nm
        field = f"actuators.{name}"
        out[name] = ActuatorParams(
            _checked(path, f"{field}.gain_scale", entry.get("gain_scale", 1.0), *GAIN_SCALE_BOUNDS,
                     " x the model's gain"),
            _checked(path, f"{field}.damping", entry.get("damping", damping0), 0.0, DAMPING_MAX_SCALE * damping0,
                     " N m s/rad", f" (up to {DAMPING_MAX_SCALE:g}x the model's)"),
            _checked(path, f"{field}.friction", entry.get("friction", float(model.dof_frictionloss[dof])), 0.0,
                     FRICTION_MAX_SHARE * rated, " N m", " (below the rated torque)"),
            delay)
    return HeadParams(out, delay, noise)


def apply_twin_params(twin: Twin, head: HeadParams) -> None:
    """Give the built twin's joints these parameters and the head its command delay. Applied after
    construction on purpose: the drive's feed-forward keeps the nominal model it was tuned to, as
    a real drive would, so the head tracks the worse for it."""
    m = twin.model
    acts = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{n}_act") for n in twin.names]
    dofs = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in twin.names]
    # The delay line starts full of the rest setpoint (reference plus the gravity feed-forward at the
    # nominal gain), as a running robot's would, not of the bare reference: no sag at start.
    twin.data.ctrl[acts] = twin.reference + twin.data.qfrc_bias[dofs] / m.actuator_gainprm[acts, 0]
    for name, p in head.actuators.items():
        act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}_act")
        dof = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]
        m.actuator_gainprm[act, 0] *= p.gain_scale
        m.actuator_biasprm[act, 1:3] *= p.gain_scale
        m.dof_damping[dof] = p.damping
        m.dof_frictionloss[dof] = p.friction
    ticks = round(head.delay_s / twin.dt_tick)
    if abs(ticks * twin.dt_tick - head.delay_s) > 1e-9:
        raise ValueError(f"delay_s {head.delay_s!r} is not a whole number of the twin's {twin.dt_tick:g} s ticks")
    twin.set_command_delay(ticks)


class LoggingTwin(Twin):
    """A twin that also records, every control tick, each servo's setpoint as sent and each joint's
    angle at that moment: the sysid log (``joint_logs``), at the control rate whatever the
    ``log_hz`` of the twin's own log."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        m = self.model
        self._rec_act = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{n}_act") for n in self.names])
        self._rec_qpos = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]
                                   for n in self.names])
        self._rec_sent: list[np.ndarray] = []
        self._rec_angle: list[np.ndarray] = []
        self._rec_t0: float | None = None
        self._rec_delay = 0
        self._rec_backlash = False

    def set_command_delay(self, ticks: int) -> None:
        super().set_command_delay(ticks)
        self._rec_delay = int(ticks)

    def set_backlash(self, rad) -> None:
        super().set_backlash(rad)
        self._rec_backlash = bool(np.any(self.backlash))

    def step(self) -> None:
        if self._rec_t0 is None:
            self._rec_t0 = self.time
        self._rec_angle.append(self.data.qpos[self._rec_qpos])
        super().step()
        # ctrl holds this tick's setpoint (after the delay line) for all of the tick's physics steps.
        self._rec_sent.append(self.data.ctrl[self._rec_act])

    def joint_logs(self) -> list[JointLog]:
        """One ``JointLog`` per actuator: the setpoint sent at each tick and the angle when sent."""
        if self._rec_backlash:
            raise ValueError("a setpoint log of a twin with backlash would hold the gear output, not the command")
        delay = self._rec_delay
        n = len(self._rec_sent) - delay
        if n < 3:
            raise ValueError("fewer than 3 control ticks recorded: nothing to log")
        # With a delay of D ticks the servo holds at tick k what was sent at tick k - D.
        sent = np.array(self._rec_sent[delay:])
        angle = np.array(self._rec_angle[:n])
        t = self._rec_t0 + np.arange(n) * self.dt_tick
        return [JointLog(name, t, sent[:, i], angle[:, i]) for i, name in enumerate(self.names)]


# --- Excitation ----------------------------------------------------------------------------------------


def excitation(actuator: str, seconds: float = 6.0, rate_hz: float = 100.0, seed: int = 0,
               amplitude_rad: float = 0.15) -> JointLog:
    """A setpoint stream for identification: steps of random height every 0.5 s plus a chirp,
    within +-amplitude (a command stream, nothing measured)."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(seconds * rate_hz)) / rate_hz
    steps = amplitude_rad * 0.6 * rng.uniform(-1, 1, size=int(seconds / 0.5) + 1)[(t / 0.5).astype(int)]
    chirp = amplitude_rad * 0.4 * np.sin(2 * np.pi * (0.3 * t + 0.25 * t ** 2))
    return JointLog(actuator, t, steps + chirp, None)


# An excitation script moves its joint over at most this share of its soft range either side of the
# range's middle (room for overshoot), and holds each target 0.3-0.8 s.
EXCITE_RANGE_SHARE = 0.45
EXCITE_HOLD_S = (0.3, 0.8)


def excitation_script(actuator: str, seconds: float = 10.0, seed: int = 0, amplitude_rad: float = 0.15) -> dict:
    """A behaviour script (``twin run --script``) that excites one actuator for identification:
    ``set`` commands to random targets within +-``amplitude_rad`` of the middle of its soft range,
    each held 0.3-0.8 s, half of them as fast as the planner allows and half slowed (0.2-0.6 s),
    so that gain, damping, friction and delay all show. Every other joint holds still."""
    from twin.specs import load_specs

    if not (math.isfinite(seconds) and 2.0 <= seconds <= MAX_FIT_LOG_S):
        raise ValueError(f"--seconds must be in [2, {MAX_FIT_LOG_S:g}] (a fit replays at most that), got {seconds!r}")
    if not (math.isfinite(amplitude_rad) and 0 < amplitude_rad <= 1.0):
        raise ValueError(f"--amplitude-rad must be in (0, 1], got {amplitude_rad!r}")
    specs = {s.name: s for s in load_specs(mujoco.MjModel.from_xml_path(str(default_model_path())))}
    if actuator not in specs:
        raise ValueError(f"--actuator: unknown actuator {actuator!r}; the twin has {', '.join(specs)}")
    lo, hi = specs[actuator].soft_range_rad
    mid = 0.5 * (lo + hi)
    amp = min(amplitude_rad, EXCITE_RANGE_SHARE * (hi - lo))
    rng = np.random.default_rng(seed)
    commands, t = [], 0.5
    while t < seconds - 0.5:
        command = {"t": round(t, 3), "cmd": "set", "actuator": actuator,
                   "target_rad": round(float(mid + amp * rng.uniform(-1.0, 1.0)), 5)}
        if rng.uniform() < 0.5:
            command["duration_s"] = round(float(rng.uniform(0.2, 0.6)), 3)
        commands.append(command)
        t += float(rng.uniform(*EXCITE_HOLD_S))
    script = {"name": f"excite_{actuator}",
              "description": f"System-identification excitation of {actuator} (seed {seed}): random steps within "
                             f"±{amp:.3g} rad of {mid:.3g} rad, fast and slowed, the other joints still.",
              "duration_s": float(seconds), "commands": commands}
    parse_script(script, script["name"], frozenset(specs))  # what twin run will accept
    return script


# --- Domain randomisation ------------------------------------------------------------------------

# Default ranges (assumptions: a servo's gain and a joint's damping and inertia within +-30 %,
# up to 5 % of the rated torque as Coulomb friction, 0-30 ms of transport delay, encoder noise
# up to 0.5 mrad). A user file overrides any of them: {"gain_scale": [0.7, 1.3], ...}.
DEFAULT_RANGES = {"gain_scale": (0.7, 1.3), "damping_scale": (0.7, 1.3), "armature_scale": (0.7, 1.3),
                  "friction_share": (0.0, 0.05), "delay_s": (0.0, 0.03), "sensor_noise_rad": (0.0, 5e-4),
                  # Total gear play per actuator, 0-0.23 deg: assumed, typical of small harmonic /
                  # planetary servo gearboxes (not measured on Ameca).
                  "backlash_rad": (0.0, 0.004)}
# Where a range may lie at all (the bounds above, with why): outside is not a head.
RANGE_BOUNDS = {"gain_scale": (*GAIN_SCALE_BOUNDS, "x the model's gain; beyond, another servo"),
                "damping_scale": (0.0, DAMPING_MAX_SCALE, "x the model's damping"),
                "armature_scale": (*ARMATURE_SCALE_BOUNDS, "x the model's armature; zero is not a servo"),
                "friction_share": (0.0, FRICTION_MAX_SHARE, "x the rated torque; above, the servo cannot move"),
                "delay_s": (0.0, MAX_DELAY_S, "s; longer is a broken link"),
                "sensor_noise_rad": (0.0, MAX_SENSOR_NOISE_RAD, "rad SD; more is a broken encoder"),
                "backlash_rad": (0.0, MAX_BACKLASH_RAD, "rad; more is a broken gearbox")}
PER_ACTUATOR = ("gain_scale", "damping_scale", "armature_scale", "friction_share", "backlash_rad")
PER_HEAD = ("delay_s", "sensor_noise_rad")


def load_ranges(path: str | Path | None) -> dict[str, tuple[float, float]]:
    """Randomisation ranges from a JSON file (defaults for what it leaves out); ValueError naming
    the file and an unknown key, a bad range or one outside ``RANGE_BOUNDS``."""
    ranges = dict(DEFAULT_RANGES)
    if path is None:
        return ranges
    for key, value in read_json_object(path, "ranges", "name: [low, high]").items():
        if key not in DEFAULT_RANGES:
            raise ValueError(f"{path}: unknown randomisation {key!r}; use {sorted(DEFAULT_RANGES)}")
        if (not isinstance(value, list) or len(value) != 2 or not all(_is_number(v) for v in value)
                or not all(math.isfinite(v) for v in value) or value[0] > value[1] or value[0] < 0):
            raise ValueError(f"{path}: {key} must be [low, high] with 0 <= low <= high, got {value!r}")
        lo, hi, why = RANGE_BOUNDS[key]
        if value[0] < lo or value[1] > hi:
            raise ValueError(f"{path}: {key} must lie within [{lo:g}, {hi:g}] ({why}), got {value!r}")
        ranges[key] = (float(value[0]), float(value[1]))
    return ranges


def draw_head(ranges: dict, rng: np.random.Generator, names: list[str]) -> dict:
    """One randomised head: per actuator (by name) gain, damping, armature and friction scale and
    backlash, one command delay and one encoder noise SD, drawn from ``ranges``."""

    def draw(key, size=None):
        lo, hi = ranges.get(key, DEFAULT_RANGES[key])  # a hand-built dict may name only some keys
        return rng.uniform(lo, hi, size)

    n = len(names)
    gain, damping, armature, friction = (draw(k, n) for k in ("gain_scale", "damping_scale", "armature_scale",
                                                              "friction_share"))
    delay = float(draw("delay_s"))
    noise = float(draw("sensor_noise_rad"))
    # Drawn last so that the other parameters keep the draws they had before backlash existed.
    backlash = draw("backlash_rad", n)
    by_name = lambda values: dict(zip(names, values.tolist()))  # noqa: E731
    return {"gain_scale": by_name(gain), "damping_scale": by_name(damping), "armature_scale": by_name(armature),
            "friction_share": by_name(friction), "delay_s": delay, "sensor_noise_rad": noise,
            "backlash_rad": by_name(backlash)}


def check_draw(draw, names: list[str], where: str) -> dict:
    """A recorded draw (``draw_head``'s shape) checked against ``RANGE_BOUNDS``; ValueError naming
    ``where`` and the field."""
    if not isinstance(draw, dict) or set(draw) != set(PER_ACTUATOR + PER_HEAD):
        raise ValueError(f"{where}: the draw must have exactly {sorted(PER_ACTUATOR + PER_HEAD)}")
    for key in PER_ACTUATOR:
        lo, hi, why = RANGE_BOUNDS[key]
        values = draw[key]
        if not isinstance(values, dict) or set(values) != set(names):
            raise ValueError(f"{where}: {key} must give a value for each of the twin's {len(names)} actuators")
        for name, v in values.items():
            _checked(where, f"{key}.{name}", v, lo, hi, "", f" ({why})")
    for key in PER_HEAD:
        lo, hi, why = RANGE_BOUNDS[key]
        _checked(where, key, draw[key], lo, hi, "", f" ({why})")
    return draw


def twin_from_draw(draw: dict, seed: int = 0, physics: str | None = None) -> Twin:
    """The twin of one drawn head (``draw_head``): built with the drawn values, so that a recorded
    draw rebuilds exactly the head it was drawn for. ``physics``: a ``twin.physics`` preset (None:
    the model file's own step and integrator)."""
    from twin.physics import configure, default_preset
    from twin.specs import load_specs

    model = mujoco.MjModel.from_xml_path(str(default_model_path()))
    physics = default_preset() if physics is None else physics
    if physics is not None:
        configure(model, physics)
    specs = load_specs(model)
    for spec in specs:
        name = spec.name
        act = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}_act")
        dof = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]
        model.actuator_gainprm[act, 0] *= draw["gain_scale"][name]
        model.actuator_biasprm[act, 1:3] *= draw["gain_scale"][name]
        model.dof_damping[dof] *= draw["damping_scale"][name]
        model.dof_armature[dof] *= draw["armature_scale"][name]
        model.dof_frictionloss[dof] = draw["friction_share"][name] * spec.rating.rated_torque_nm
    twin = Twin(model, specs, rng=np.random.default_rng(seed), log_hz=None)
    twin.set_command_delay(round(draw["delay_s"] / twin.dt_tick))
    twin.set_backlash([draw["backlash_rad"][name] for name in twin.names])
    return twin


def randomised_twin(ranges: dict, rng: np.random.Generator, seed: int = 0):
    """A twin whose every actuator has its own gain, damping, armature, friction and backlash
    drawn from ``ranges``, with one command delay; returns (twin, the draw as ``draw_head``
    gives it, the sensor noise SD)."""
    from twin.specs import load_specs

    names = [s.name for s in load_specs(mujoco.MjModel.from_xml_path(str(default_model_path())))]
    drawn = draw_head(ranges, rng, names)
    return twin_from_draw(drawn, seed), drawn, drawn["sensor_noise_rad"]


def model_digest() -> str:
    """SHA-256 of the compiled twin model and its actuator side file: a replay must run the same head."""
    from twin.specs import default_specs_path

    model = mujoco.MjModel.from_xml_path(str(default_model_path()))
    buffer = np.zeros(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    digest = hashlib.sha256(buffer.tobytes())
    digest.update(default_specs_path().read_bytes())
    return digest.hexdigest()
