"""The study that chose the physics step and integrator.

``python -m twin.physics_study`` runs the shipped behaviour scripts and a random command stream
at several steps and integrators and compares each with a converged reference (RK4 at 0.25 ms):
the worst joint deviation (also against a 1 ms run of the same integrator), the wear figures
(Miner damage, RMS torque, peak winding temperature rise) of the worst actuator, and the
real-time factor of the full twin loop. It writes ``docs/physics_step.md`` and the table in
``models/ameca/README.md``.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from twin import behaviours as bh
from twin.physics import configure
from twin.runtime import Twin, default_model_path

WEAR_FIGURES = ("miner_damage", "rms_torque_nm", "peak_winding_rise_c")


def random_stream(seed: int, seconds: float, names: list[str]) -> list[bh.Command]:
    """Valid random commands of every behaviour type, about 1.7 a second (the study's stream)."""
    rng = np.random.default_rng(seed)
    commands: list[bh.Command] = []
    t = 0.0
    while t < seconds:
        k = int(rng.integers(0, 7))
        if k == 0:
            commands.append(bh.GazeAt(t, (float(rng.uniform(0.5, 2)), float(rng.uniform(-1.5, 1.5)),
                                          float(rng.uniform(0.5, 2)))))
        elif k == 1:
            commands.append(bh.Nod(t, float(rng.uniform(0.02, 0.2)), int(rng.integers(1, 4)), float(rng.uniform(1, 3))))
        elif k == 2:
            commands.append(bh.Backchannel(t, ("nod", "smile", "brow_raise"), float(rng.uniform(0.3, 1.5))))
        elif k == 3:
            commands.append(bh.Blink(t))
        elif k == 4:
            commands.append(bh.Speak(t, float(rng.uniform(0.5, 3))))
        elif k == 5:
            commands.append(bh.Idle(t, bool(rng.integers(0, 2))))
        else:
            commands.append(bh.SetJoint(t, str(rng.choice(names)), float(rng.uniform(-1, 1))))
        t += float(rng.exponential(0.6))
    return commands


def run_case(commands, seconds: float, physics, model_path=None) -> tuple[dict, float]:
    """Run ``commands`` for ``seconds`` under ``physics``; the log, the wear summary and the wall time."""
    model = configure(mujoco.MjModel.from_xml_path(str(model_path or default_model_path())), physics)
    twin = Twin.create(model=model, seed=0)
    for command in commands:
        twin.schedule(command)
    start = time.perf_counter()
    twin.run(seconds)
    wall = time.perf_counter() - start
    summary = twin.wear.summary()["actuators"]
    figures = {name: {"miner_damage": a["miner_damage"], "rms_torque_nm": a["rms_torque_nm"],
                      "peak_winding_rise_c": a["peak_winding_c"] - a["ambient_c"]} for name, a in summary.items()}
    return {"q": twin.log()["q"], "wear": figures, "names": twin.names}, wall


def compare(run: dict, reference: dict) -> dict:
    """Worst joint deviation (rad, and which joint) and, per wear figure, the worst actuator's
    relative error. Actuators whose figure is under 0.1 % of the largest are left out: a
    relative error of a vanishing quantity says nothing."""
    dev = np.abs(run["q"] - reference["q"]).max(axis=0)
    out = {"deviation_rad": float(dev.max()), "deviation_joint": run["names"][int(dev.argmax())]}
    for figure in WEAR_FIGURES:
        ref = {n: v[figure] for n, v in reference["wear"].items()}
        big = max(abs(v) for v in ref.values())
        errors = {n: abs(run["wear"][n][figure] / ref[n] - 1.0) for n in ref if big > 0 and abs(ref[n]) > 1e-3 * big}
        worst = max(errors, key=errors.get) if errors else ""
        out[figure] = errors.get(worst, 0.0)
        out[f"{figure}_actuator"] = worst
    return out


CANDIDATES: tuple[tuple[float, str], ...] = (
    (0.001, "implicitfast"), (0.002, "implicitfast"), (0.005, "implicitfast"),
    (1 / 700, "RK4"), (1 / 600, "RK4"), (0.002, "RK4"), (0.0025, "RK4"), (1 / 300, "RK4"), (0.005, "RK4"),
)


def study(seconds: float = 20.0, progress=None) -> list[dict]:
    names = Twin.create(seed=0).names
    cases = {name: (bh.load_script(name).commands, min(seconds, bh.load_script(name).duration_s))
             for name in bh.builtin_script_names()}
    cases["random stream"] = (random_stream(1, seconds, names), seconds)
    rows = []
    for case, (commands, length) in cases.items():
        converged, _ = run_case(commands, length, (0.00025, "RK4"))
        one_ms = {integ: run_case(commands, length, (0.001, integ))[0] for integ in {c[1] for c in CANDIDATES}}
        for step, integ in CANDIDATES:
            run, wall = run_case(commands, length, (step, integ))
            row = {"case": case, "step_ms": step * 1e3, "integrator": integ, "real_time_factor": length / wall,
                   **compare(run, converged),
                   "deviation_vs_1ms_rad": float(np.abs(run["q"] - one_ms[integ]["q"]).max())}
            rows.append(row)
            if progress:
                progress(row)
    return rows


def markdown(rows: list[dict]) -> str:
    lines = ["| case | integrator | step (ms) | joint deviation vs converged (rad) | vs 1 ms, same integrator (rad) | "
             "Miner damage error | RMS torque error | winding rise error | loop real-time factor |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['integrator']} | {r['step_ms']:.2f} | {r['deviation_rad']:.1e} ({r['deviation_joint']}) | "
            f"{r['deviation_vs_1ms_rad']:.1e} | {100 * r['miner_damage']:.1f} % ({r['miner_damage_actuator']}) | "
            f"{100 * r['rms_torque_nm']:.1f} % | {100 * r['peak_winding_rise_c']:.1f} % | {r['real_time_factor']:.0f} |")
    return "\n".join(lines)


README_START, README_END = "<!-- physics-step:start -->", "<!-- physics-step:end -->"


def _write_docs(rows: list[dict], root: Path) -> list[Path]:
    from twin.atomic import atomic_write_text

    worst = {}
    for r in rows:
        key = (r["integrator"], r["step_ms"])
        w = worst.setdefault(key, {"deviation_rad": 0.0, "miner_damage": 0.0, "rms_torque_nm": 0.0,
                                   "peak_winding_rise_c": 0.0, "rtf": []})
        for k in ("deviation_rad", "miner_damage", "rms_torque_nm", "peak_winding_rise_c"):
            w[k] = max(w[k], r[k])
        w["rtf"].append(r["real_time_factor"])
    summary = ["| integrator | step (ms) | worst joint deviation (rad) | worst Miner damage error | "
               "worst RMS torque error | worst winding rise error | median loop real-time factor |",
               "|---|---|---|---|---|---|---|"]
    for (integ, step), w in worst.items():
        summary.append(f"| {integ} | {step:.2f} | {w['deviation_rad']:.1e} | {100 * w['miner_damage']:.1f} % | "
                       f"{100 * w['rms_torque_nm']:.1f} % | {100 * w['peak_winding_rise_c']:.1f} % | "
                       f"{float(np.median(w['rtf'])):.0f} |")
    block = "\n".join([README_START, "", *summary, "", README_END])
    doc = root / "docs" / "physics_step.md"
    atomic_write_text(doc, "\n".join([
        "# The physics step: the comparison behind the default", "",
        "Regenerated by `python -m twin.physics_study`. Each case runs 20 s (or the script's length) under each "
        "integrator and step and is compared with RK4 at 0.25 ms (converged: RK4 at 1 ms is within 1e-6 rad of it). "
        "Errors are the worst over joints (deviation, sampled at 100 Hz) and over actuators (wear figures; "
        "actuators under 0.1 % of the largest figure left out). Real-time factors are of the full twin loop on the "
        "machine that ran the study, under whatever else it was running: compare them within a table only.", "",
        "## Worst case over the cases", "", *summary, "", "## Per case", "", markdown(rows), ""]))
    written = [doc]
    readme = root / "models" / "ameca" / "README.md"
    if readme.exists():
        text = readme.read_text(encoding="utf-8")
        if README_START in text and README_END in text:
            text = re.sub(re.escape(README_START) + ".*?" + re.escape(README_END), lambda _: block, text, flags=re.S)
            atomic_write_text(readme, text)
            written.append(readme)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m twin.physics_study", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="length of each case (default 20 s)")
    parser.add_argument("--root", default=str(Path(__file__).resolve().parent.parent),
                     help="repository root to write docs/ and models/ameca/README.md into")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.seconds) and 1.0 <= args.seconds <= 600.0):
        parser.error("--seconds must be in [1, 600]")

    def progress(row):
        print(f"{row['case']:14s} {row['integrator']:12s} {row['step_ms']:5.2f} ms: deviation {row['deviation_rad']:.1e} rad, "
              f"Miner {100 * row['miner_damage']:.1f} %, RMS torque {100 * row['rms_torque_nm']:.1f} %, "
              f"winding {100 * row['peak_winding_rise_c']:.1f} %, {row['real_time_factor']:.0f}x", file=sys.stderr, flush=True)

    rows = study(args.seconds, progress)
    for path in _write_docs(rows, Path(args.root)):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
