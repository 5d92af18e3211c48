"""Random command streams against the twin's hard limits.

``python -m twin.fuzz --streams 10000`` drives the twin with random streams of valid and
invalid commands through the Python API (the way a controller or a script would) and checks,
on every control tick, that

* no joint passes its MJCF range by more than ``JOINT_TOLERANCE_DEG`` (MuJoCo's soft limit
  constraint yields a little under load),
* no reference leaves the soft range (the planner's promise),
* references keep their velocity, acceleration and jerk limits,
* nothing but the documented rejection (``CommandError`` at ``schedule``) is raised, and every
  state stays finite.

Streams mix every behaviour type, and are batched (many commands on one tick), interleaved and
conflicting (several behaviours on the same joints), and re-targeted on every tick (a gaze
target or a joint target jumping every 10 ms). The twin runs its default, accurate physics
(whatever ``AMECA_SIM_PHYSICS`` says). Prints a summary and exits 1 on any violation.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from twin import behaviours as bh

JOINT_TOLERANCE_DEG = 0.05
# References stay in the soft range up to floating-point rounding of the planner's polynomials.
REF_TOLERANCE_DEG = math.degrees(1e-9)
STREAM_SECONDS = 3.0
JERK_SLACK = 0.01


def _value(rng: np.random.Generator, lo: float, hi: float, bad_share: float) -> float:
    """A value in [lo, hi], or (with probability ``bad_share``) one the validator must refuse
    or clamp: non-finite, huge, or out of range."""
    if rng.random() < bad_share:
        return float(rng.choice([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e9, hi * 10 + 1, lo - 5]))
    return float(rng.uniform(lo, hi))


def random_stream(rng: np.random.Generator, names: list[str], seconds: float = STREAM_SECONDS,
                  bad_share: float = 0.1) -> list[bh.Command]:
    """One random stream: a mixture of the four patterns, every behaviour type."""
    commands: list[bh.Command] = []
    joints = list(names) + ["tail"]  # an unknown actuator now and then

    def point(bad=bad_share):
        # Targets near and far, behind the head, above and below it, and near the eyes.
        far = rng.random() < 0.2
        scale = 50.0 if far else 2.5
        return (_value(rng, -scale, scale, bad), _value(rng, -scale, scale, bad), _value(rng, -1.0, 3.5, bad))

    def one(t: float) -> bh.Command:
        k = int(rng.integers(0, 8))
        if k == 0:
            return bh.GazeAt(t, point())
        if k == 1:
            return bh.Nod(t, _value(rng, 0.0, 0.5, bad_share), int(rng.integers(-1, 22)), _value(rng, 0.2, 6.5, bad_share))
        if k == 2:
            kinds = tuple(rng.choice(["nod", "brow_raise", "smile", "wink"], size=int(rng.integers(0, 4)), replace=False))
            return bh.Backchannel(t, kinds, _value(rng, 0.0, 2.0, bad_share))
        if k == 3:
            return bh.Blink(t, _value(rng, 0.1, 2.0, bad_share))
        if k == 4:
            return bh.Speak(t, _value(rng, 0.05, 4.0, bad_share), _value(rng, 1.0, 10.0, bad_share))
        if k == 5:
            return bh.Idle(t, bool(rng.integers(0, 2)))
        duration = None if rng.random() < 0.5 else _value(rng, 0.0, 1.0, bad_share)
        return bh.SetJoint(t, str(rng.choice(joints)), _value(rng, -2.0, 2.0, bad_share), duration)

    pattern = int(rng.integers(0, 4))
    if pattern == 0:  # interleaved: random behaviours at random times
        t = 0.0
        while t < seconds:
            commands.append(one(t))
            t += float(rng.exponential(0.3))
    elif pattern == 1:  # batched: bursts of commands on the same tick
        for t in rng.uniform(0.0, seconds, size=int(rng.integers(1, 5))):
            commands.extend(one(float(t)) for _ in range(int(rng.integers(2, 12))))
    elif pattern == 2:  # conflicting: behaviours fighting over the same joints
        family = str(rng.choice(["neck", "eye", "lid", "lip", "jaw", "brow"]))
        members = [n for n in names if n.startswith(family)]
        for t in np.sort(rng.uniform(0.0, seconds, size=int(rng.integers(4, 16)))):
            t = float(t)
            commands.append(bh.SetJoint(t, str(rng.choice(members)), _value(rng, -2.0, 2.0, bad_share),
                                        None if rng.random() < 0.5 else float(rng.uniform(0.0, 0.5))))
            commands.append(one(t))
            if family in ("neck", "eye"):
                commands.append(bh.GazeAt(t, point()))
    else:  # re-targeted every tick, for a stretch
        start = float(rng.uniform(0.0, seconds / 2))
        ticks = int(rng.integers(20, 150))
        joint = str(rng.choice(names))
        gaze = rng.random() < 0.6
        for k in range(ticks):
            t = start + 0.01 * k
            if gaze:
                commands.append(bh.GazeAt(t, point(bad=0.02)))
            else:
                commands.append(bh.SetJoint(t, joint, float(rng.choice([-2.0, 2.0])) * float(rng.random()), None))
        commands.extend(one(float(t)) for t in rng.uniform(0.0, seconds, size=int(rng.integers(0, 6))))
    return commands


def check_stream(twin, stream: list[bh.Command], seconds: float = STREAM_SECONDS) -> dict:
    """Run ``stream`` on a fresh ``twin`` and return what broke (empty lists and zeros if nothing)."""
    rejected = 0
    for command in stream:
        try:
            twin.schedule(command)
        except bh.CommandError:
            rejected += 1  # the documented rejection
    lo, hi, soft_lo, soft_hi = (twin.limits[k] for k in ("lo", "hi", "soft_lo", "soft_hi"))
    lim = twin.limits
    worst_joint = worst_ref = 0.0
    worst_joint_name = worst_ref_name = ""
    kinematic = []
    error = None
    prev_a = None
    try:
        for _ in range(round(seconds / twin.dt_tick)):
            twin.step()
            q, ref = twin.joint_angles(), twin.reference
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(ref))):
                error = "non-finite state"
                break
            over = np.maximum(q - hi, lo - q)
            i = int(np.argmax(over))
            if over[i] > worst_joint:
                worst_joint, worst_joint_name = float(over[i]), twin.names[i]
            over = np.maximum(ref - soft_hi, soft_lo - ref)
            i = int(np.argmax(over))
            if over[i] > worst_ref:
                worst_ref, worst_ref_name = float(over[i]), twin.names[i]
            v, a = twin.ref_velocity, twin.ref_acceleration
            if np.any(np.abs(v) > lim["max_velocity"] * (1 + 1e-6)):
                kinematic.append("velocity")
            if np.any(np.abs(a) > lim["max_acceleration"] * (1 + 1e-6)):
                kinematic.append("acceleration")
            # Jerk from accelerations a tick apart: ruckig's samples run up to 0.2 % over it (seen
            # on a plan's first tick from rest); the check allows 1 %.
            if prev_a is not None and np.any(np.abs(a - prev_a) / twin.dt_tick > lim["max_jerk"] * (1 + JERK_SLACK)):
                kinematic.append("jerk")
            prev_a = a.copy()
    except Exception as exc:  # noqa: BLE001 - every undocumented exception is a finding
        error = f"{type(exc).__name__}: {exc}"
    return {"rejected": rejected, "joint_excess_deg": math.degrees(worst_joint), "joint": worst_joint_name,
            "ref_excess_deg": math.degrees(worst_ref), "ref_joint": worst_ref_name,
            "kinematic": sorted(set(kinematic)), "error": error}


def _worker(args: tuple[int, int, int]) -> list[dict]:
    seed, start, count = args
    import mujoco

    from twin.runtime import Twin, default_model_path

    model = mujoco.MjModel.from_xml_path(str(default_model_path()))
    out = []
    for k in range(start, start + count):
        rng = np.random.default_rng([seed, k])
        twin = Twin.create(model=model, seed=k, log_hz=None, physics="accurate")  # the guarantee's physics
        stream = random_stream(rng, twin.names)
        result = check_stream(twin, stream)
        result["stream"] = k
        out.append(result)
    return out


def violations(result: dict) -> list[str]:
    found = []
    if result["joint_excess_deg"] > JOINT_TOLERANCE_DEG:
        found.append(f"joint {result['joint']} {result['joint_excess_deg']:.3f} deg past its range")
    if result["ref_excess_deg"] > REF_TOLERANCE_DEG:
        found.append(f"reference {result['ref_joint']} {result['ref_excess_deg']:.2e} deg out of the soft range")
    found += [f"reference {k} limit" for k in result["kinematic"]]
    if result["error"]:
        found.append(result["error"])
    return found


def fuzz(streams: int, seed: int = 0, jobs: int = 1, progress=None) -> dict:
    """Run ``streams`` random streams (stream k is seeded by (seed, k), so any one re-runs alone)."""
    chunk = max(1, min(200, streams // max(1, jobs * 4) or 1))
    tasks = [(seed, s, min(chunk, streams - s)) for s in range(0, streams, chunk)]
    results: list[dict] = []
    t0 = time.perf_counter()
    if jobs <= 1:
        for task in tasks:
            results += _worker(task)
            if progress:
                progress(len(results), streams, time.perf_counter() - t0)
    else:
        with ProcessPoolExecutor(jobs) as pool:
            for part in pool.map(_worker, tasks):
                results += part
                if progress:
                    progress(len(results), streams, time.perf_counter() - t0)
    bad = [(r["stream"], violations(r)) for r in results if violations(r)]
    return {
        "streams": len(results), "seed": seed, "seconds_each": STREAM_SECONDS,
        "rejected_commands": sum(r["rejected"] for r in results),
        "worst_joint_excess_deg": max(r["joint_excess_deg"] for r in results),
        "worst_ref_excess_deg": max(r["ref_excess_deg"] for r in results),
        "failing_streams": bad,
        "wall_s": time.perf_counter() - t0,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m twin.fuzz", description=__doc__.split("\n\n")[0])
    parser.add_argument("--streams", type=int, default=1000, help="number of random streams (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="seed; stream k draws from (seed, k)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    args = parser.parse_args(argv)
    if args.streams < 1 or args.jobs < 1:
        parser.error("--streams and --jobs must be >= 1")

    def progress(done, total, elapsed):
        eta = elapsed / done * (total - done)
        print(f"\r{done}/{total} streams, {elapsed:.0f} s, ETA {eta:.0f} s", end="", file=sys.stderr, flush=True)

    report = fuzz(args.streams, args.seed, args.jobs, progress)
    print(file=sys.stderr)
    print(f"{report['streams']} streams of {STREAM_SECONDS:g} s (seed {args.seed}): "
          f"{report['rejected_commands']} bad commands rejected; worst joint excess "
          f"{report['worst_joint_excess_deg']:.3f} deg (tolerance {JOINT_TOLERANCE_DEG}); worst reference "
          f"excess over the soft range {report['worst_ref_excess_deg']:.2e} deg; "
          f"{len(report['failing_streams'])} failing streams; {report['wall_s']:.0f} s")
    for stream, found in report["failing_streams"][:20]:
        print(f"  stream {stream}: {'; '.join(found)}")
    return 1 if report["failing_streams"] else 0


if __name__ == "__main__":
    sys.exit(main())
