"""``ameca-sim transfer``: a policy's closed-loop interviews on randomised heads, against
pass / fail thresholds.

Each trial draws a head from the randomisation ranges (``twin.transfer.draw_head``: per actuator
gain, damping, armature, friction and backlash; one command delay; encoder noise) and runs the
same patient and seed as a nominal-head session. Per trial: the worst joint's tracking error (RMS,
deg), the final gaze error (deg), the backchannel timing error (median |landing latency - nominal
landing latency|, s), the metric degradation (1 - return / nominal return) and the shortest
projected service interval (h); the full draw, per actuator, so that ``replay_trial`` rebuilds
the head and reruns the trial exactly; and each failed criterion with the actuator it points at.
Thresholds (defaults below, or a JSON file) decide pass / fail per trial and criterion.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from twin.atomic import atomic_write_json, atomic_write_text, finite_json

DEFAULT_THRESHOLDS = {"tracking_rms_deg": 1.0, "gaze_error_deg": 2.0, "backchannel_timing_error_s": 0.08,
                      "return_degradation": 0.05, "min_service_interval_h": 1000.0}
HIGHER_IS_BETTER = {"min_service_interval_h"}
# Where a threshold may lie (assumptions): an angle error beyond 90 deg, a timing error beyond 10 s,
# a degradation beyond the whole return or a service interval beyond a century asks nothing.
THRESHOLD_BOUNDS = {"tracking_rms_deg": (0.0, 90.0), "gaze_error_deg": (0.0, 90.0),
                    "backchannel_timing_error_s": (0.0, 10.0), "return_degradation": (0.0, 1.0),
                    "min_service_interval_h": (0.0, 876_000.0)}
# 5 % / 95 % percentiles need at least 20 trials (one trial per 5 % tail); fewer get mean, min,
# median and max only.
MIN_TRIALS_FOR_PERCENTILES = 20


def load_thresholds(path) -> dict:
    """Thresholds from a JSON file (defaults for what it leaves out); ValueError naming the file and
    the field for an unknown key, a non-number (booleans included) or a value outside its bounds."""
    from twin.transfer import read_json_object

    thresholds = dict(DEFAULT_THRESHOLDS)
    if path is None:
        return thresholds
    for key, value in read_json_object(path, "thresholds", "name: limit").items():
        if key not in DEFAULT_THRESHOLDS:
            raise ValueError(f"{path}: unknown threshold {key!r}; use {sorted(DEFAULT_THRESHOLDS)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{path}: threshold {key} must be a finite number, got {value!r}")
        lo, hi = THRESHOLD_BOUNDS[key]
        if not lo <= value <= hi:
            raise ValueError(f"{path}: threshold {key} must be in [{lo:g}, {hi:g}], got {value!r}")
        thresholds[key] = float(value)
    return thresholds


def _latencies(result: dict) -> np.ndarray:
    return np.array([b["landed_s"] - b["command_s"] for b in result["backchannels"] if math.isfinite(b["landed_s"])])


def run_trial(controller, k: int, seed: int, draw: dict, limits: dict, physics: str | None = None) -> dict:
    """Trial ``k``: the nominal session and the session on the head of ``draw``, scored against
    ``limits``, both on ``physics`` (a ``twin.physics`` preset; None: the model's own).
    Deterministic in (policy, seed + k, draw, physics)."""
    from control.closed_loop.session import PATIENT_EYES
    from twin.runtime import NOD_JOINT, Twin
    from twin.transfer import captured_mujoco_warnings, check_stable, twin_from_draw

    with captured_mujoco_warnings():
        nominal = controller.session(seed=seed + k, twin=Twin.create(seed=seed + k, log_hz=None,
                                                                     physics=physics)).run()
        twin = twin_from_draw(draw, seed=seed + k, physics=physics)
        session = controller.session(seed=seed + k, twin=twin, sensor_noise_rad=draw["sensor_noise_rad"])
        result = session.run()
        check_stable(twin.data, f"trial {k}")  # an unstable head is an error, not a verdict
    base, lat = _latencies(nominal), _latencies(result)
    timing = float(np.median(np.abs(lat - np.median(base)))) if lat.size and base.size else 0.0
    wear = result["wear"]["total"]
    interval = wear["min_service_interval_h"]
    rms = twin.tracking_rms_deg()
    gaze_joints = {n: v for n, v in rms.items() if n.startswith(("eye_", "neck_"))}
    row = {"trial": k, "session_seed": seed + k, "patient": result["patient_id"],
           "tracking_rms_deg": max(rms.values()), "gaze_error_deg": twin.gaze_error_deg(PATIENT_EYES),
           "backchannel_timing_error_s": timing, "return_degradation": 1.0 - result["return"] / nominal["return"],
           "min_service_interval_h": interval if interval is not None else math.inf,
           "mistimed_backchannels": result["mistimed_backchannels"],
           "nominal_mistimed": nominal["mistimed_backchannels"], "draw": draw,
           # The twin delays by whole control ticks: the delay the head had.
           "applied_delay_s": round(draw["delay_s"] / twin.dt_tick) * twin.dt_tick}
    # The actuator each criterion points at: the worst-tracking joint; the worst eye or neck joint
    # for gaze; the nod joint for backchannel timing; the limiting actuator for the service
    # interval; none for the return (the whole interview).
    pointer = {"tracking_rms_deg": max(rms, key=rms.get), "gaze_error_deg": max(gaze_joints, key=gaze_joints.get),
               "backchannel_timing_error_s": NOD_JOINT, "return_degradation": None,
               "min_service_interval_h": wear.get("limiting_actuator")}
    row["pass"] = {key: bool(row[key] >= limit if key in HIGHER_IS_BETTER else row[key] <= limit)
                   for key, limit in limits.items()}
    row["passed"] = all(row["pass"].values())
    row["failures"] = [{"criterion": key, "value": row[key], "threshold": limits[key],
                        "direction": ">=" if key in HIGHER_IS_BETTER else "<=", "actuator": pointer[key]}
                       for key, ok in row["pass"].items() if not ok]
    return row


def describe(row: dict) -> str:
    """A trial's verdict in one line: pass, or each failed criterion with its value, limit and actuator."""
    if row["passed"]:
        return "pass"
    def value(v):  # strict JSON holds an infinite value as null
        return "inf" if v is None else f"{v:.4g}"

    return "FAIL: " + "; ".join(f"{f['criterion']} {value(f['value'])} (limit {f['direction']} {f['threshold']:g})"
                                + (f" at {f['actuator']}" if f["actuator"] else "") for f in row["failures"])


def transfer(policy: str, trials: int, out, ranges=None, thresholds=None, seed: int = 0, log=None,
             physics: str | None = None, overwrite: bool = False) -> dict:
    """``trials`` randomised heads for ``policy`` into ``out``: ``transfer.json`` (every trial's
    draw, figures, verdict and failures) and ``transfer.md``. ``physics``: a ``twin.physics``
    preset (None: the model's own; ``"fast"`` runs about three times quicker but its wear figures,
    the service interval, are not to be read). Refuses an ``out`` that already holds a
    ``transfer.json`` (``overwrite``: it is moved aside first) and, like every output folder, one
    another process writes (``twin.runfolder``); bad ranges or thresholds raise ValueError before
    anything is written."""
    from control.closed_loop.session import checkpoint_paths, policy_from
    from twin.runfolder import claim
    from twin.transfer import draw_head, load_ranges, model_digest

    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    out = Path(out)
    if (out / "transfer.json").exists() and not overwrite:
        raise ValueError(f"{out / 'transfer.json'} exists: a finished transfer test is never overwritten; "
                         "pick another --out, or --overwrite to move it aside first")
    inputs = checkpoint_paths([policy]) + [p for p in (ranges, thresholds) if isinstance(p, (str, Path))]
    ranges, limits = load_ranges(ranges), load_thresholds(thresholds)
    if physics is None:
        from twin.physics import default_preset

        physics = default_preset()  # recorded, so that a replay runs the same physics
    if physics is not None:
        from twin.physics import PRESETS

        if physics not in PRESETS:
            raise ValueError(f"unknown physics preset {physics!r}; known: {', '.join(PRESETS)}")
    controller = policy_from(policy)
    names = _names()
    rows = []
    with claim(out, overwrite=overwrite, what="transfer test", log=log, resumable=False, inputs=inputs):
        for k in range(trials):
            draw = draw_head(ranges, np.random.default_rng([seed, k]), names)
            row = run_trial(controller, k, seed, draw, limits, physics)
            rows.append(row)
            if log:
                log(f"trial {k + 1}/{trials}: {describe(row)} (tracking {row['tracking_rms_deg']:.2f} deg, "
                    f"gaze {row['gaze_error_deg']:.2f} deg, backchannel timing {1000 * row['backchannel_timing_error_s']:.0f}"
                    f" ms, degradation {row['return_degradation']:+.3f})")
        summary = summarise(rows, limits)
        report = {"policy": policy, "trials": trials, "seed": seed, "ranges": {k: list(v) for k, v in ranges.items()},
                  "thresholds": limits, "pass_rate": float(np.mean([r["passed"] for r in rows])), "summary": summary,
                  "model_digest": model_digest(), "physics": physics,
                  "trials_detail": rows}
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "transfer.md", markdown(report))
        atomic_write_json(out / "transfer.json", report, indent=2)  # last: its presence marks a finished run
        return report


def summarise(rows: list[dict], limits: dict) -> dict:
    """Per criterion: threshold, pass rate, and over the trials with a finite value mean, min,
    median, max, and the 5 % / 95 % percentiles only from ``MIN_TRIALS_FOR_PERCENTILES`` trials."""
    summary = {}
    for key in DEFAULT_THRESHOLDS:
        values = np.array([r[key] for r in rows], float)
        finite = values[np.isfinite(values)]
        stats = {}
        if finite.size:
            stats = {"mean": float(finite.mean()), "min": float(finite.min()), "median": float(np.median(finite)),
                     "max": float(finite.max())}
            if finite.size >= MIN_TRIALS_FOR_PERCENTILES:
                stats |= {"p5": float(np.percentile(finite, 5)), "p95": float(np.percentile(finite, 95))}
        summary[key] = {"threshold": limits[key], "pass_rate": float(np.mean([r["pass"][key] for r in rows])),
                        "finite_trials": int(finite.size), **stats}
    return summary


def _model():
    import mujoco

    from twin.runtime import default_model_path
    from twin.specs import load_specs

    model = mujoco.MjModel.from_xml_path(str(default_model_path()))
    return model, load_specs(model)


def _names() -> list[str]:
    return [s.name for s in _model()[1]]


def comparable(row: dict) -> dict:
    """A trial row as transfer.json holds it (strict JSON: an infinite interval is null)."""
    return json.loads(json.dumps(finite_json(row), allow_nan=False))


def replay_trial(path, trial: int, log=None) -> dict:
    """Rerun trial ``trial`` of the transfer test recorded in ``path`` (a transfer.json) on its
    recorded draw, with its policy, seed and thresholds. Returns {"recorded", "replayed", "same",
    "differences"}. ValueError naming the file for a malformed record, a trial it does not hold, or a
    twin model that changed since (then the trial cannot be rerun exactly)."""
    from control.closed_loop.session import policy_from
    from twin.transfer import check_draw, model_digest, read_json_object

    path = Path(path)
    report = read_json_object(path, "transfer record", "a transfer.json written by ameca-sim transfer")
    for key in ("policy", "seed", "thresholds", "trials_detail", "model_digest"):
        if key not in report:
            raise ValueError(f"{path}: {key} missing: not a transfer.json written by ameca-sim transfer")
    rows = report["trials_detail"]
    if not isinstance(rows, list) or not all(isinstance(r, dict) and "trial" in r for r in rows):
        raise ValueError(f"{path}: trials_detail must be a list of trials")
    chosen = [r for r in rows if r["trial"] == trial]
    if not chosen:
        raise ValueError(f"{path}: --replay-trial {trial}: the record holds trials "
                         f"{[r['trial'] for r in rows]}")
    recorded = chosen[0]
    if report["model_digest"] != model_digest():
        raise ValueError(f"{path}: model_digest: the twin's model changed since this run: trial {trial} "
                         "cannot be rerun exactly")
    seed = report["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"{path}: seed must be a whole number, got {seed!r}")
    if not isinstance(report["policy"], str):
        raise ValueError(f"{path}: policy must be a string, got {report['policy']!r}")
    limits = _checked_thresholds(report["thresholds"], path)
    physics = report.get("physics")
    if physics is not None:
        from twin.physics import PRESETS

        if physics not in PRESETS:
            raise ValueError(f"{path}: physics must be null or one of {sorted(PRESETS)}, got {physics!r}")
    draw = check_draw(recorded.get("draw"), _names(), f"{path}: trials_detail[{trial}].draw")
    if log:
        log(f"replaying trial {trial} of {path} ({report['policy']}, session seed {seed + trial})")
    # null: the model file's own physics, which the matching model digest pins: "accurate",
    # whatever AMECA_SIM_PHYSICS says now.
    replayed = comparable(run_trial(policy_from(report["policy"]), trial, seed, draw, limits,
                                    physics or "accurate"))
    differences = sorted(k for k in set(recorded) | set(replayed) if recorded.get(k) != replayed.get(k))
    return {"recorded": recorded, "replayed": replayed, "same": not differences, "differences": differences}


def _checked_thresholds(raw, path) -> dict:
    if not isinstance(raw, dict) or set(raw) != set(DEFAULT_THRESHOLDS):
        raise ValueError(f"{path}: thresholds must give each of {sorted(DEFAULT_THRESHOLDS)}")
    for key, value in raw.items():
        lo, hi = THRESHOLD_BOUNDS[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
            raise ValueError(f"{path}: thresholds.{key} must be a number in [{lo:g}, {hi:g}], got {value!r}")
    return {k: float(v) for k, v in raw.items()}


def markdown(report: dict) -> str:
    tails = report["trials"] >= MIN_TRIALS_FOR_PERCENTILES
    columns = ("mean", "min", "p5", "median", "p95", "max") if tails else ("mean", "min", "median", "max")
    heads = {"p5": "5 %", "p95": "95 %"}
    lines = [f"**Transfer test** of `{report['policy']}`: {report['trials']} randomised heads, "
             f"{report['pass_rate']:.0%} of trials pass every threshold"
             + (f" (physics preset {report['physics']})" if report.get("physics") else ""), "",
             "| criterion | threshold | " + " | ".join(heads.get(c, c) for c in columns) + " | pass rate |",
             "|---|---|" + "---|" * len(columns) + "---|"]
    for key, s in report["summary"].items():
        sign = "≥" if key in HIGHER_IS_BETTER else "≤"
        cells = [f"{s[k]:.4g}" if k in s else "n/a" for k in columns]
        lines.append(f"| {key} | {sign} {s['threshold']:g} | " + " | ".join(cells) + f" | {s['pass_rate']:.0%} |")
    if not tails:
        lines += ["", f"5 % and 95 % percentiles need at least {MIN_TRIALS_FOR_PERCENTILES} trials; "
                      f"this test has {report['trials']}."]
    lines += ["", "| trial | verdict | delay applied (drawn), ms | noise (mrad) |", "|---|---|---|---|"]
    for row in report["trials_detail"]:
        draw = row["draw"]
        lines.append(f"| {row['trial']} | {describe(row)} | {1000 * row['applied_delay_s']:.0f} "
                     f"({1000 * draw['delay_s']:.1f}) | {1000 * draw['sensor_noise_rad']:.3f} |")
    lines += ["", "Each trial's full draw (per actuator gain, damping, armature, friction, backlash) is in "
                  "transfer.json; `ameca-sim transfer --replay-trial N --from transfer.json` reruns one."]
    return "\n".join(lines) + "\n"
