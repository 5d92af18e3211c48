"""Sim-to-real plumbing: command streams and joint logs in a plain format, and system
identification of the twin's actuator parameters from a log.

Log format (CSV, one row per sample and actuator, header required)::

    time_s,actuator,target_rad,measured_rad
    0.000,neck_upper_pitch,0.0,0.0
    0.010,neck_upper_pitch,0.0021,0.0003
    ...

``target_rad`` is the position setpoint sent to the servo at ``time_s``; ``measured_rad`` the
joint angle read back (left empty in an exported command stream). Samples of one actuator are
in increasing time at a constant rate. Anything else (missing columns, non-numbers, NaN,
unknown actuator, times going backwards or unevenly spaced) is a ``LogFormatError`` naming the
line.

``identify`` fits, for one actuator, the servo gain (the position gain kp and its velocity gain
kv, as one scale factor), the joint damping, the Coulomb friction (MuJoCo frictionloss) and the
command delay, so that the twin's physics fed the logged setpoints reproduces the measured
angles (``scipy.optimize.least_squares`` on log-scaled parameters, the delay as a continuous
shift of the setpoint stream). The other joints hold their first setpoint.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np

from twin.atomic import atomic_write_text
from twin.runtime import default_model_path

HEADER = ("time_s", "actuator", "target_rad", "measured_rad")


class LogFormatError(ValueError):
    """A command stream or joint log that does not follow the documented format."""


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


def write_log(path: str | Path, logs: list[JointLog]) -> Path:
    """Writes logs (command streams when ``measured_rad`` is None) in the format above, atomically."""
    lines = [",".join(HEADER)]
    for log in logs:
        for k, t in enumerate(log.time_s):
            measured = "" if log.measured_rad is None else f"{log.measured_rad[k]:.9g}"
            lines.append(f"{t:.6f},{log.actuator},{log.target_rad[k]:.9g},{measured}")
    return atomic_write_text(Path(path), "\n".join(lines) + "\n")


def read_log(path: str | Path, actuators: set[str] | None = None) -> dict[str, JointLog]:
    """Reads a log; ``actuators`` (the twin's names) to refuse unknown ones."""
    path = Path(path)
    try:
        handle = open(path, newline="")
    except OSError as error:
        raise LogFormatError(f"{path}: cannot read ({error.strerror})") from None
    rows: dict[str, list[tuple[float, float, float | None]]] = {}
    with handle:
        reader = csv.reader(handle)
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
            if not all(math.isfinite(v) for v in (t, target) + ((measured,) if measured is not None else ())):
                raise LogFormatError(f"{path}: line {line}: non-finite value")
            series = rows.setdefault(name, [])
            if series and t <= series[-1][0]:
                raise LogFormatError(f"{path}: line {line}: time {t} does not increase for {name}")
            series.append((t, target, measured))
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
        has = ~np.isnan(a[:, 2])
        if has.any() and not has.all():
            raise LogFormatError(f"{path}: {name}: measured_rad is missing on some rows")
        out[name] = JointLog(name, a[:, 0], a[:, 1], a[:, 2] if has.all() else None)
    return out


class ReplaySim:
    """The twin's physics for one actuator fed a setpoint stream (no planner: the log's setpoints
    are what the servo saw)."""

    def __init__(self, actuator: str, model_path: str | Path | None = None):
        self.model = mujoco.MjModel.from_xml_path(str(model_path or default_model_path()))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{actuator}_act")
        joint = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, actuator)
        if self.act < 0 or joint < 0:
            raise ValueError(f"the twin has no actuator {actuator!r}")
        self.qpos, self.dof = m.jnt_qposadr[joint], m.jnt_dofadr[joint]
        self.kp0 = float(m.actuator_gainprm[self.act, 0])
        self.kv0 = float(-m.actuator_biasprm[self.act, 2])
        self.nominal = ActuatorParams(1.0, float(m.dof_damping[self.dof]), float(m.dof_frictionloss[self.dof]), 0.0)

    def simulate(self, log: JointLog, params: ActuatorParams) -> np.ndarray:
        """Measured angle at each log sample, had the joint these parameters."""
        m, d = self.model, self.data
        kp, kv = self.kp0 * params.gain_scale, self.kv0 * params.gain_scale
        m.actuator_gainprm[self.act, 0] = kp
        m.actuator_biasprm[self.act, 1:3] = (-kp, -kv)
        m.dof_damping[self.dof] = max(params.damping, 0.0)
        m.dof_frictionloss[self.dof] = max(params.friction, 0.0)
        mujoco.mj_resetData(m, d)
        d.qpos[self.qpos] = log.target_rad[0]
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        dt = m.opt.timestep
        sub = max(1, round(log.dt_s / dt))
        out = np.empty(len(log.time_s))
        delayed = np.interp(log.time_s[0] + np.arange(len(log.time_s) * sub) * dt - params.delay_s,
                            log.time_s, log.target_rad)
        for k in range(len(log.time_s)):
            out[k] = d.qpos[self.qpos]
            for j in range(sub):
                d.ctrl[self.act] = delayed[k * sub + j]
                mujoco.mj_step(m, d)
        return out


def excitation(actuator: str, seconds: float = 6.0, rate_hz: float = 100.0, seed: int = 0,
               amplitude_rad: float = 0.15) -> JointLog:
    """A setpoint stream for identification: steps of random height every 0.5 s plus a chirp,
    within +-amplitude (a command stream, nothing measured)."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(seconds * rate_hz)) / rate_hz
    steps = amplitude_rad * 0.6 * rng.uniform(-1, 1, size=int(seconds / 0.5) + 1)[(t / 0.5).astype(int)]
    chirp = amplitude_rad * 0.4 * np.sin(2 * np.pi * (0.3 * t + 0.25 * t ** 2))
    return JointLog(actuator, t, steps + chirp, None)


def identify(log: JointLog, model_path: str | Path | None = None, initial: ActuatorParams | None = None) -> dict:
    """Fit ``ActuatorParams`` so the twin reproduces ``log``'s measured angles; returns the fit,
    the residual RMS (rad and deg) and the nominal parameters."""
    from scipy.optimize import least_squares

    if log.measured_rad is None:
        raise LogFormatError(f"{log.actuator}: the log has no measured_rad column values; nothing to fit")
    sim = ReplaySim(log.actuator, model_path)
    start = initial or sim.nominal
    floor = 1e-4  # friction and damping live on a log scale: start them above zero

    def unpack(x):
        return ActuatorParams(math.exp(x[0]), math.exp(x[1]), math.exp(x[2]), x[3])

    def residual(x):
        return sim.simulate(log, unpack(x)) - log.measured_rad

    x0 = np.array([math.log(start.gain_scale), math.log(max(start.damping, floor)),
                   math.log(max(start.friction, 0.01)), start.delay_s])
    fit = least_squares(residual, x0, bounds=([-3, -9, -9, 0.0], [3, 3, 2, 0.2]), x_scale=[0.3, 0.3, 0.5, 0.01],
                        diff_step=[1e-3, 1e-3, 1e-3, 1e-2])
    params = unpack([float(v) for v in fit.x])
    rms = float(np.sqrt(np.mean(fit.fun ** 2)))
    return {"actuator": log.actuator, "params": asdict(params), "nominal": asdict(sim.nominal),
            "residual_rms_rad": rms, "residual_rms_deg": math.degrees(rms), "evaluations": int(fit.nfev),
            "samples": len(log.time_s)}


# --- Domain randomisation ------------------------------------------------------------------------

# Default ranges (assumptions: a servo's gain and a joint's damping and inertia within +-30 %,
# up to 5 % of the rated torque as Coulomb friction, 0-30 ms of transport delay, encoder noise
# up to 0.5 mrad). A user file overrides any of them: {"gain_scale": [0.7, 1.3], ...}.
DEFAULT_RANGES = {"gain_scale": (0.7, 1.3), "damping_scale": (0.7, 1.3), "armature_scale": (0.7, 1.3),
                  "friction_share": (0.0, 0.05), "delay_s": (0.0, 0.03), "sensor_noise_rad": (0.0, 5e-4),
                  # Total gear play per actuator, 0-0.23 deg: assumed, typical of small harmonic /
                  # planetary servo gearboxes (not measured on Ameca).
                  "backlash_rad": (0.0, 0.004)}


def read_json_object(path: str | Path, what: str, shape: str) -> dict:
    """A user's JSON settings file as a dict; ValueError naming the file if it is unreadable or
    not an object (``what``: e.g. "ranges"; ``shape``: what its entries look like)."""

    try:
        raw = json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"{path}: not a readable JSON {what} file ({error})") from None
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: expected an object of {shape}")
    return raw


def load_ranges(path: str | Path | None) -> dict[str, tuple[float, float]]:
    """Randomisation ranges from a JSON file (defaults for what it leaves out); ValueError naming
    an unknown key or a bad range."""
    ranges = dict(DEFAULT_RANGES)
    if path is None:
        return ranges
    for key, value in read_json_object(path, "ranges", "name: [low, high]").items():
        if key not in DEFAULT_RANGES:
            raise ValueError(f"{path}: unknown randomisation {key!r}; use {sorted(DEFAULT_RANGES)}")
        if (not isinstance(value, list) or len(value) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
                or not all(math.isfinite(v) for v in value) or value[0] > value[1] or value[0] < 0):
            raise ValueError(f"{path}: {key} must be [low, high] with 0 <= low <= high, got {value!r}")
        ranges[key] = (float(value[0]), float(value[1]))
    return ranges


def randomised_twin(ranges: dict, rng: np.random.Generator, seed: int = 0):
    """A twin whose every actuator has its own gain, damping, armature, friction and backlash
    drawn from ``ranges``, with one command delay; returns (twin, the drawn values, the sensor
    noise SD)."""
    from twin.runtime import Twin
    from twin.specs import load_specs

    model = mujoco.MjModel.from_xml_path(str(default_model_path()))
    specs = load_specs(model)

    def draw(key, size=None):
        lo, hi = ranges.get(key, DEFAULT_RANGES[key])  # a hand-built dict may name only some keys
        return rng.uniform(lo, hi, size)

    n = len(specs)
    gain, damping, armature, friction = (draw(k, n) for k in ("gain_scale", "damping_scale", "armature_scale",
                                                              "friction_share"))
    for i, spec in enumerate(specs):
        act = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{spec.name}_act")
        dof = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, spec.name)]
        model.actuator_gainprm[act, 0] *= gain[i]
        model.actuator_biasprm[act, 1:3] *= gain[i]
        model.dof_damping[dof] *= damping[i]
        model.dof_armature[dof] *= armature[i]
        model.dof_frictionloss[dof] = friction[i] * spec.rating.rated_torque_nm
    twin = Twin(model, specs, rng=np.random.default_rng(seed), log_hz=None)
    delay = float(draw("delay_s"))
    twin.set_command_delay(round(delay / twin.dt_tick))
    noise = float(draw("sensor_noise_rad"))
    # Drawn last so that the other parameters keep the draws they had before backlash existed.
    backlash = draw("backlash_rad", n)
    twin.set_backlash(backlash)
    drawn = {"gain_scale": gain.tolist(), "damping_scale": damping.tolist(), "armature_scale": armature.tolist(),
             "friction_share": friction.tolist(), "delay_s": delay, "sensor_noise_rad": noise,
             "backlash_rad": backlash.tolist()}
    return twin, drawn, noise


def identify_log(path: str | Path, actuator: str | None = None, out: str | Path | None = None) -> dict[str, dict]:
    """Fit gain, damping, friction and delay per actuator of a joint log (``read_log`` format): every
    actuator in the log, or only ``actuator``; with ``out``, the fits also go to ``out/sysid.json``.
    A malformed log, an unknown actuator or one without samples raises ``LogFormatError``."""
    from twin.specs import load_specs

    names = {s.name for s in load_specs(mujoco.MjModel.from_xml_path(str(default_model_path())))}
    logs = read_log(path, names)
    chosen = [actuator] if actuator else sorted(logs)
    missing = [a for a in chosen if a not in logs]
    if missing:
        raise LogFormatError(f"{path}: no samples for {missing}")
    fits = {name: identify(logs[name]) for name in chosen}
    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        atomic_write_text(Path(out) / "sysid.json", json.dumps(fits, indent=2))
    return fits
