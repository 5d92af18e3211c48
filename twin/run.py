"""Run a behaviour script on the twin and write its logs and wear report into one folder."""

from __future__ import annotations

import io
import json
import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from twin.atomic import atomic_write_bytes, atomic_write_text
from twin.behaviours import MAX_RUN_S, load_script
from twin.runtime import Twin
from twin.wear import WearBudget, write_report

# The in-memory log is kept under this many rows (6 x 32 float64 each, ~200 MB), so long
# runs are decimated automatically: an 8-hour run logs at 4.5 Hz unless told otherwise.
MAX_LOG_ROWS = 130_000


def auto_log_hz(seconds: float, control_hz: float = 100.0) -> float:
    return min(control_hz, MAX_LOG_ROWS / seconds)


def limit_usage(log: dict[str, np.ndarray], twin: Twin) -> dict[str, dict[str, float]]:
    """Peak |velocity|, |acceleration| and |jerk| of the references as shares of the limits.

    Velocity and acceleration are ruckig's own outputs; jerk is the finite difference of the
    acceleration between consecutive logged samples (exact for ruckig's piecewise-constant
    jerk when the log is not decimated)."""
    lim = twin.limits
    usage = {"velocity": np.abs(log["ref_v"]).max(axis=0, initial=0.0) / lim["max_velocity"],
             "acceleration": np.abs(log["ref_a"]).max(axis=0, initial=0.0) / lim["max_acceleration"]}
    if len(log["t"]) > 1:
        dt = np.diff(log["t"])[:, None]
        jerk = np.abs(np.diff(log["ref_a"], axis=0) / dt).max(axis=0)
    else:
        jerk = np.zeros(len(twin.names))
    usage["jerk"] = jerk / lim["max_jerk"]
    return {kind: dict(zip(twin.names, np.round(v, 6).tolist())) for kind, v in usage.items()}


def run_script_to_dir(
    script: str,
    out_dir: str | os.PathLike[str],
    *,
    seconds: float | None = None,
    seed: int = 0,
    log_hz: float | None = None,
    budget: WearBudget | None = None,
    progress: Callable[[float, float], None] | None = None,
    params: str | os.PathLike[str] | None = None,
    log_csv: str | os.PathLike[str] | None = None,
    physics: str | None = None,
) -> dict:
    """Run ``script`` (a built-in name or a JSON path) and write into ``out_dir``:
    ``config.json``, ``log.npz``, ``events.jsonl``, ``tracking.json`` and the wear report
    (``wear.json``, ``wear.md``, ``wear.png``). The log rate defaults to the 100 Hz control
    rate, decimated for long runs (see ``MAX_LOG_ROWS``); tracking statistics and the wear
    ledger always use every control tick. Returns the tracking summary.

    ``params``: a JSON file of known head parameters (``twin.transfer.load_twin_params``) given to
    the twin; ``log_csv``: also write the sysid log (``twin.transfer`` CSV: every actuator's setpoint
    and angle at every control tick, the file's encoder noise added to the angles), refused if the
    file exists; ``physics``: a ``twin.physics`` preset (None: the model's own, accurate). Bad input
    raises ValueError before anything is written."""
    from twin import transfer
    from twin.physics import default_preset, integrator_name

    if log_csv is not None and Path(log_csv).exists():
        raise ValueError(f"{log_csv} exists: a finished log is never overwritten; pick another --log-csv")
    head = transfer.load_twin_params(params) if params is not None else None
    twin = (transfer.LoggingTwin if log_csv is not None else Twin).create(seed=seed, physics=physics)
    parsed = load_script(script, frozenset(twin.names))
    duration = parsed.duration_s if seconds is None else float(seconds)
    if not (math.isfinite(duration) and 0 < duration <= MAX_RUN_S):
        raise ValueError(f"--seconds must be a positive number of at most {MAX_RUN_S:g} (a day), got {seconds!r}")
    if log_csv is not None and duration > transfer.MAX_CSV_LOG_S:
        raise ValueError(f"--log-csv keeps every tick: runs of at most {transfer.MAX_CSV_LOG_S:g} s, got {duration:g}")
    if head is not None:
        transfer.apply_twin_params(twin, head)
    log_hz = auto_log_hz(duration) if log_hz is None else log_hz
    twin.set_log_hz(log_hz)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    config = {"script": parsed.name, "script_source": parsed.source, "seconds": duration,
              "seed": seed, "physics_hz": round(1.0 / twin.model.opt.timestep),
              "physics": physics or default_preset() or "accurate", "integrator": integrator_name(twin.model),
              "control_hz": round(1.0 / twin.dt_tick), "log_hz": log_hz,
              "params": head.as_json() if head is not None else None,
              "log_csv": str(log_csv) if log_csv is not None else None}
    atomic_write_text(out / "config.json", json.dumps(config, indent=2) + "\n")

    twin.schedule_script(parsed)
    chunk_s = 1.0
    done = 0.0
    with transfer.captured_mujoco_warnings():  # an unstable run is one error line, not a warning per step
        while done < duration - 1e-9:
            step = min(chunk_s, duration - done)
            twin.run(step)
            done += step
            transfer.check_stable(twin.data, f"twin run of {parsed.name}")
            if progress:
                progress(done, duration)

    log = twin.log()
    buffer = io.BytesIO()
    np.savez_compressed(buffer, names=np.array(twin.names), **log)
    atomic_write_bytes(out / "log.npz", buffer.getvalue())
    atomic_write_text(out / "events.jsonl", "".join(json.dumps(e) + "\n" for e in twin.events))
    rms = twin.tracking_rms_deg()
    tracking = {
        "seconds": duration,
        "tracking_rms_deg": {k: round(v, 5) for k, v in rms.items()},
        "tracking_rms_deg_max": round(max(rms.values()), 5),
        "limit_usage": limit_usage(log, twin),
        "gaze_error_deg_final": (round(twin.gaze_error_deg(), 5)
                                 if twin.gaze_target is not None else None),
        "clamp_events": sum(e["event"] == "clamp" for e in twin.events),
    }
    atomic_write_text(out / "tracking.json", json.dumps(tracking, indent=2) + "\n")
    write_report(twin.wear.summary(budget or WearBudget()), out)
    if log_csv is not None:
        write_joint_log(twin, log_csv, head.sensor_noise_rad if head is not None else 0.0, seed)
    return tracking


def write_joint_log(twin, path: str | os.PathLike[str], sensor_noise_rad: float = 0.0, seed: int = 0) -> Path:
    """A ``LoggingTwin``'s setpoint log as ``twin.transfer`` CSV at ``path``, with Gaussian encoder
    noise of ``sensor_noise_rad`` (seeded) on the measured angles."""
    from twin.transfer import write_log

    logs = twin.joint_logs()
    if sensor_noise_rad > 0:
        rng = np.random.default_rng([seed, 16])  # its own stream: the run's draws are untouched
        for log in logs:
            log.measured_rad = log.measured_rad + rng.normal(0.0, sensor_noise_rad, log.measured_rad.shape)
    return write_log(path, logs)


def snapshot_to_png(out: str | Path, size: tuple[int, int] = (480, 400),
                    cameras: tuple[str, ...] = ("face_front", "three_quarter"), seed: int = 0) -> tuple[int, int]:
    """The head after a second looking at the patient's eyes, rendered from ``cameras`` side by
    side into the PNG ``out``; returns (width, height) of the image."""
    from twin import behaviours as bh
    from twin.render import render_views, write_png

    twin = Twin.create(seed=seed)
    twin.schedule(bh.GazeAt(0.0, (1.1, 0.0, 1.17)))
    twin.run(1.0)
    image = render_views(twin.model, twin.data, list(cameras), *size)
    write_png(out, image)
    return image.shape[1], image.shape[0]
