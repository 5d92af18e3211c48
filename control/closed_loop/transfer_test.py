"""``ameca-sim transfer``: a policy's closed-loop interviews on randomised heads, against
pass / fail thresholds.

Each trial draws a head from the randomisation ranges (``twin.transfer.randomised_twin``: per
actuator gain, damping, armature, friction and backlash; one command delay; encoder noise) and
runs the same patient and seed as a nominal-head session. Per trial: the worst joint's tracking
error (RMS, deg), the final gaze error (deg), the backchannel timing error (median |landing
latency - nominal landing latency|, s), the metric degradation (1 - return / nominal return) and
the shortest projected service interval (h), with the drawn delay, noise and backlash.
Thresholds (defaults below, or a JSON file) decide pass / fail per trial and criterion.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from twin.atomic import atomic_write_text

DEFAULT_THRESHOLDS = {"tracking_rms_deg": 1.0, "gaze_error_deg": 2.0, "backchannel_timing_error_s": 0.08,
                      "return_degradation": 0.05, "min_service_interval_h": 1000.0}
HIGHER_IS_BETTER = {"min_service_interval_h"}


def load_thresholds(path) -> dict:
    from twin.transfer import read_json_object

    thresholds = dict(DEFAULT_THRESHOLDS)
    if path is None:
        return thresholds
    for key, value in read_json_object(path, "thresholds", "name: limit").items():
        if key not in DEFAULT_THRESHOLDS:
            raise ValueError(f"{path}: unknown threshold {key!r}; use {sorted(DEFAULT_THRESHOLDS)}")
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{path}: threshold {key} must be a finite number, got {value!r}")
        thresholds[key] = float(value)
    return thresholds


def _latencies(result: dict) -> np.ndarray:
    return np.array([b["landed_s"] - b["command_s"] for b in result["backchannels"] if math.isfinite(b["landed_s"])])


def transfer(policy: str, trials: int, out, ranges=None, thresholds=None, seed: int = 0, log=None) -> dict:
    from control.closed_loop.session import PATIENT_EYES, policy_from
    from twin.transfer import load_ranges, randomised_twin

    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    ranges, limits = load_ranges(ranges), load_thresholds(thresholds)
    controller = policy_from(policy)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for k in range(trials):
        nominal = controller.session(seed=seed + k).run()
        twin, drawn, noise = randomised_twin(ranges, np.random.default_rng([seed, k]), seed=seed + k)
        session = controller.session(seed=seed + k, twin=twin, sensor_noise_rad=noise)
        result = session.run()
        base, lat = _latencies(nominal), _latencies(result)
        timing = float(np.median(np.abs(lat - np.median(base)))) if lat.size and base.size else 0.0
        interval = result["wear"]["total"]["min_service_interval_h"]
        row = {"trial": k, "patient": result["patient_id"],
               "tracking_rms_deg": max(twin.tracking_rms_deg().values()),
               "gaze_error_deg": twin.gaze_error_deg(PATIENT_EYES), "backchannel_timing_error_s": timing,
               "return_degradation": 1.0 - result["return"] / nominal["return"],
               "min_service_interval_h": interval if interval is not None else float("inf"),
               "mistimed_backchannels": result["mistimed_backchannels"], "nominal_mistimed": nominal["mistimed_backchannels"],
               "delay_s": drawn["delay_s"], "sensor_noise_rad": noise,
               "backlash_rad": dict(zip(twin.names, drawn["backlash_rad"]))}
        row["pass"] = {key: (row[key] >= limit if key in HIGHER_IS_BETTER else row[key] <= limit)
                       for key, limit in limits.items()}
        row["passed"] = all(row["pass"].values())
        rows.append(row)
        if log:
            log(f"trial {k + 1}/{trials}: {'pass' if row['passed'] else 'FAIL'} "
                f"(tracking {row['tracking_rms_deg']:.2f} deg, gaze {row['gaze_error_deg']:.2f} deg, "
                f"backchannel timing {1000 * timing:.0f} ms, degradation {row['return_degradation']:+.3f})")
    summary = {}
    for key in DEFAULT_THRESHOLDS:
        values = np.array([r[key] for r in rows], float)
        finite = values[np.isfinite(values)]
        summary[key] = {"threshold": limits[key], "pass_rate": float(np.mean([r["pass"][key] for r in rows])),
                        **({"mean": float(finite.mean()), "p5": float(np.percentile(finite, 5)),
                            "median": float(np.median(finite)), "p95": float(np.percentile(finite, 95))}
                           if finite.size else {})}
    report = {"policy": policy, "trials": trials, "seed": seed, "ranges": {k: list(v) for k, v in ranges.items()},
              "thresholds": limits, "pass_rate": float(np.mean([r["passed"] for r in rows])), "summary": summary,
              "trials_detail": rows}
    atomic_write_text(out / "transfer.json", json.dumps(report, indent=2, default=float))
    atomic_write_text(out / "transfer.md", _markdown(report))
    return report


def _markdown(report: dict) -> str:
    lines = [f"**Transfer test** of `{report['policy']}`: {report['trials']} randomised heads, "
             f"{report['pass_rate']:.0%} of trials pass every threshold", "",
             "| criterion | threshold | mean | 5 % | median | 95 % | pass rate |", "|---|---|---|---|---|---|---|"]
    for key, s in report["summary"].items():
        sign = "≥" if key in HIGHER_IS_BETTER else "≤"
        cells = [f"{s[k]:.4g}" if k in s else "n/a" for k in ("mean", "p5", "median", "p95")]
        lines.append(f"| {key} | {sign} {s['threshold']:g} | " + " | ".join(cells) + f" | {s['pass_rate']:.0%} |")
    return "\n".join(lines) + "\n"
