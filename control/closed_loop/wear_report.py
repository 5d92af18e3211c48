"""``ameca-sim wear-report``: actuator wear of closed-loop interviews, per policy, side by side.

Each policy interviews ``patients`` patients back to back on one twin (``control.closed_loop.session``), as a
robot running a screening clinic would; the twin's wear ledger (``twin.wear``) then gives, per
actuator, the consumption per hour of interviewing, its budget share (use per hour / the family's
budget per hour, ``twin.wear.BUDGET_SHARE_NOTE``), the projected service interval and the hottest
winding. ``hours`` projects the per-hour rates over a planned
deployment: the share of the actuator's life (Miner damage or bearing life, whichever runs out
first) that ``hours`` of interviewing would use. Writes ``wear_report.json``,
``wear_report.md``, ``wear_report.png`` and each policy's full ledger report in its own folder.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from twin.atomic import atomic_save_figure, atomic_write_text
from twin.wear import BUDGET_SHARE_NOTE, share_cell, worst_budget_share

TOP_ACTUATORS = 10  # rows of the comparison table: the actuators nearest (or over) their budget


def _label(spec: str) -> str:
    return spec if spec in ("reference", "rule") else re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(spec).parent.name
                                                             + "_" + Path(spec).stem).strip("_")


def policy_wear(spec: str, patients: int, seed: int = 0) -> dict:
    """Interview ``patients`` patients with policy ``spec`` on one nominal twin; the ledger summary."""
    from control.closed_loop.session import policy_from
    from twin.runtime import Twin

    controller = policy_from(spec)
    twin = Twin.create(seed=seed, log_hz=None)
    results = []
    for k in range(patients):
        results.append(controller.session(seed=seed + k, twin=twin).run())
    summary = twin.wear.summary()
    summary["interviews"] = [{"patient": r["patient_id"], "return": r["return"], "backchannels": len(r["backchannels"]),
                              "mistimed_backchannels": r["mistimed_backchannels"]} for r in results]
    return summary


def wear_report(policies: list[str], out: str | Path, patients: int = 3, hours: float = 100.0, seed: int = 0,
                log=None) -> dict:
    from twin.wear import write_report

    if not policies:
        raise ValueError("give at least one --policy")
    if not (math.isfinite(hours) and hours > 0):
        raise ValueError(f"hours must be finite and > 0, got {hours}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    labels = [_label(p) for p in policies]
    if len(set(labels)) != len(labels):
        labels = [f"{i}_{label}" for i, label in enumerate(labels)]
    summaries = {}
    for label, spec in zip(labels, policies):
        summaries[label] = policy_wear(spec, patients, seed)
        write_report(summaries[label], out / label)
        if log:
            log(f"{label}: {patients} interviews, {summaries[label]['elapsed_s'] / 60:.1f} simulated minutes")
    first = next(iter(summaries.values()))

    def nearest_budget(name: str) -> tuple[float, float]:  # highest share first, then shortest life
        return (-max(worst_budget_share(s["actuators"][name]) for s in summaries.values()),
                min(s["actuators"][name]["service_interval_h"] or math.inf for s in summaries.values()))

    ranked = sorted(first["actuators"], key=nearest_budget)[:TOP_ACTUATORS]
    rows = []
    for name in ranked:
        row = {"actuator": name}
        for label, s in summaries.items():
            a = s["actuators"][name]
            worst = worst_budget_share(a)
            interval = a["service_interval_h"]
            life = hours / interval if interval and math.isfinite(interval) else 0.0
            row[label] = {"worst_budget_share_per_hour": worst, "worst_resource": a["worst_resource"],
                          "over_budget": worst > 1.0, "budget_plan": a["budget"]["plan"],
                          "life_used_in_hours": life, "service_interval_h": a["service_interval_h"],
                          "peak_winding_c": a["peak_winding_c"], "per_hour": a["per_hour"],
                          "budget_per_hour": a["budget_per_hour"]}
        rows.append(row)
    report = {"policies": dict(zip(labels, policies)), "patients": patients, "hours": hours, "seed": seed,
              "simulated_s": {k: s["elapsed_s"] for k, s in summaries.items()},
              "interviews": {k: s["interviews"] for k, s in summaries.items()},
              "total": {k: s["total"] for k, s in summaries.items()}, "actuators": rows}
    atomic_write_text(out / "wear_report.json", json.dumps(report, indent=2, allow_nan=False, default=str))
    atomic_write_text(out / "wear_report.md", _markdown(report, labels))
    _plot(report, labels, out / "wear_report.png")
    return report


def _interval(h) -> str:
    return "∞" if h is None or not math.isfinite(h) else f"{h:.3g}"


def _markdown(report: dict, labels: list[str]) -> str:
    hours = report["hours"]
    lines = [f"**Actuator wear per policy** ({report['patients']} closed-loop interviews each; projected over "
             f"{hours:g} h of interviewing; the {TOP_ACTUATORS} actuators nearest their budget)", "",
             f"{BUDGET_SHARE_NOTE} Each cell: hourly budget share (its wear mode) / life used in {hours:g} h /"
             " service interval h / peak winding °C. ⚠ marks a row over budget under the policies named.", "",
             "| actuator | over budget | " + " | ".join(labels) + " |",
             "|---|---|" + "---|" * len(labels)]
    for row in report["actuators"]:
        over = [label for label in labels if row[label]["over_budget"]]
        cells = [f"{share_cell(row[label]['worst_budget_share_per_hour'], row[label]['worst_resource'])} / "
                 f"{row[label]['life_used_in_hours']:.2%} / {_interval(row[label]['service_interval_h'])} / "
                 f"{row[label]['peak_winding_c']:.1f}" for label in labels]
        lines.append(f"| {row['actuator']} | {'⚠ ' + ', '.join(over) if over else '—'} | " + " | ".join(cells) + " |")
    lines += ["", "| policy | simulated min | highest budget share (actuator, mode) | actuators over budget "
              "| min service interval h (limiting actuator) | hottest winding °C |", "|---|---|---|---|---|---|"]
    for label in labels:
        t = report["total"][label]
        over = t["over_budget"]
        lines.append(f"| {label} | {report['simulated_s'][label] / 60:.1f} "
                     f"| {t['worst_actuator'] or '—'} {share_cell(t['worst_budget_share'], t['worst_resource'])} "
                     f"| {len(over)}{' (' + ', '.join(over) + ')' if over else ''} "
                     f"| {_interval(t['min_service_interval_h'])} ({t['limiting_actuator']}) "
                     f"| {t['peak_winding_c']:.1f} |")
    return "\n".join(lines) + "\n"


def _plot(report: dict, labels: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["actuator"] for r in report["actuators"]]
    fig, (share_ax, life_ax) = plt.subplots(1, 2, figsize=(13, 4.2))
    width = 0.8 / len(labels)
    x = np.arange(len(names))
    for k, label in enumerate(labels):
        share_ax.bar(x + k * width, [r[label]["worst_budget_share_per_hour"] for r in report["actuators"]], width,
                     label=label)
        life_ax.bar(x + k * width, [r[label]["service_interval_h"] or np.nan for r in report["actuators"]], width,
                    label=label)
    share_ax.axhline(1.0, color="k", ls="--", lw=1, label="on budget")
    share_ax.set(ylabel="budget share (use per hour / budget per hour)", title="Budget share: > 1 wears faster "
                 "than the service plan")
    life_ax.set_yscale("log")
    life_ax.set(ylabel="projected service interval (h)", title="Service interval per actuator and policy")
    for ax in (share_ax, life_ax):
        ax.set_xticks(x + width * (len(labels) - 1) / 2, names, rotation=35, ha="right", fontsize=8)
        ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_save_figure(fig, path)
