"""Fit the perception-error model (``control.interview.perceived``) to rendered interviews.

``python -m control.experiments.fit_perception [--episodes N] [--seed S] [--out PATH]``: plays
``N`` training-split interviews (default 32) under the reactive reference rule twice, once with
every observation's window rendered on the extractor's training appearances (B) and once on the
never-fitted appearances in a dimmer room (B′), keeping each frame's truth and the extractor's
reading, and each answer heard from its espeak-ng voicing (``control.interview.heard``). From them
it fits the gaze-aversion read-out (a logistic regression on B's frames) and, per condition, the
per-frame error model (recorded windows of residuals with their κ) and the audio errors (recorded
answers' onset, pause and rate errors with their κ), on the first three quarters of the
interviews; on the last quarter (other interviews) the report compares the features the robot
gets (affect, aversion share, head-motion energy) against the truth, for the renders and for the
error model on the same states, and says how well each window's κ tracks its error. (The recording plays the rule on a provisional, constant aversion read-out;
it only shapes which states are visited.) Writes
``control/interview/data/perception_noise.json`` (atomically).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from control.interview import perceived as pc


def _concat(records: list[tuple[dict, dict]]) -> tuple[dict, dict]:
    states = {k: np.concatenate([s[k] for s, _ in records]) for k in records[0][0]}
    readings = {k: np.concatenate([r[k] for _, r in records]) for k in records[0][1]}
    return states, readings


def record(condition: str, episodes: int, seed: int, log=None) -> tuple[dict, dict]:
    """Every perceived window's frame states and readings of ``episodes`` training interviews."""
    from control.experiments.train import play_first_episodes
    from control.interview.batched import BatchedInterviewEnv
    from control.interview.reference import reactive_reference_action

    env = BatchedInterviewEnv(episodes, observation="dict", split="train")
    hook = pc.perceiver(condition, record=True, avert_coef=[0.0] * (1 + pc.N_AVERT_FEATURES))
    env.core.perceive = hook
    env.core.hear = pc.hearer(condition)
    env.core.hear.records = []
    start = time.perf_counter()
    play_first_episodes(env, reactive_reference_action, seed)
    if log:
        log(f"fit_perception: {condition}: {hook.readings.frames} frames rendered and "
            f"{env.core.hear.answers} answers heard in {time.perf_counter() - start:.0f} s")
    hook.readings.close()
    return (*_concat(hook.records), env.core.hear.records)


def _truth_features(states: dict) -> dict:
    from twin.perception import AUS

    aus = states["aus"]
    head = states["pose"][:, :, 2:5]
    speed = np.abs(np.diff(head, axis=1)) / pc.FRAME_DT_S
    same = states["averted"][:, 1:] == states["averted"][:, :-1]  # head motion within one gaze state
    energy = ((speed ** 2).sum(2) * same).sum(1) / np.maximum(same.sum(1), 1)
    return {"affect": (aus[:, :, AUS.index("AU12")] - aus[:, :, AUS.index("AU04")]).mean(1),
            "share": states["averted"].mean(1), "log10_energy": np.log10(np.maximum(energy, 1e-6))}


def feature_errors(states: dict, readings: dict, coef) -> dict:
    """RMS error and correlation of the perceived window features against the truth (windows
    with a face found)."""
    out = pc.aggregate(readings, coef)
    truth = _truth_features(states)
    seen = out["face_found"] & out["pose_found"]
    perceived = {"affect": out["affect"], "share": out["share"],
                 "log10_energy": np.log10(np.maximum(np.nan_to_num(out["energy"], nan=1e-6), 1e-6))}
    result = {"windows": int(len(seen)), "windows_with_face": int(seen.sum()),
              "kappa_face_mean": float(out["kappa_face"].mean()), "kappa_face_sd": float(out["kappa_face"].std()),
              "frames_found": float(out["frames_found"].mean())}
    from twin.kappa import spearman

    for k in perceived:
        a, b = perceived[k][seen], truth[k][seen]
        result[f"{k}_rmse"] = float(np.sqrt(np.mean((a - b) ** 2))) if a.size else 0.0
        result[f"{k}_r"] = float(np.corrcoef(a, b)[0, 1]) if a.size > 2 and np.ptp(a) > 0 and np.ptp(b) > 0 else 0.0
    # does the window's κ_face say how far off its affect is (the error model must keep this)
    result["kappa_face_affect_error_spearman"] = spearman(out["kappa_face"][seen], np.abs(
        perceived["affect"] - truth["affect"])[seen]) if seen.sum() > 2 else 0.0
    # ... and κ_pose how far off its head-motion energy is
    result["kappa_pose_energy_error_spearman"] = spearman(out["kappa_pose"][seen], np.abs(
        perceived["log10_energy"] - truth["log10_energy"])[seen]) if seen.sum() > 2 else 0.0
    return result


def audio_errors(records: list[tuple]) -> dict:
    """How far the heard audio features are from the patient model's, per answer."""
    r = np.array([rec[1:] for rec in records], float)
    onset, pause, rate = r[:, 3] - r[:, 0], np.log(r[:, 4] / r[:, 1]), np.log(r[:, 5] / r[:, 2])

    def med_abs(v):
        v = v[np.isfinite(v)]
        return float(np.median(np.abs(v))) if v.size else 0.0

    from twin.kappa import predicts

    # does κ_audio say how far off an answer's audio features are: the error of the pause and rate
    # features (|log ratio|, summed; answers with a pause heard)
    error = np.abs(np.nan_to_num(pause)) + np.abs(np.nan_to_num(rate))
    ok = np.isfinite(pause) & np.isfinite(rate)
    figures = predicts(r[ok, 6], error[ok]) if ok.sum() > 3 else {"kappa_error_spearman": 0.0,
                                                                  "kappa_worst_quartile_auroc": 0.5}
    return {"answers": int(len(r)), "onset_error_s_median_abs": med_abs(onset),
            "pause_log_ratio_median_abs": med_abs(pause), "rate_log_ratio_median_abs": med_abs(rate),
            "kappa_audio_mean": float(np.mean(r[:, 6])), "onset_found_share": float(np.isfinite(r[:, 3]).mean()),
            "kappa_error_spearman": figures["kappa_error_spearman"],
            "kappa_worst_quartile_auroc": figures["kappa_worst_quartile_auroc"]}


def avert_accuracy(states: dict, readings: dict, coef) -> float:
    found = (readings["face_confidence"] > pc.FOUND) & states["look"]
    feats = pc.avert_features(readings["pose"][:, :, 2:5], readings["pose"][:, :, 0:2], found)
    p = pc.avert_probability(feats, coef)
    return float(np.mean((p[found] > 0.5) == states["averted"][found]))


def fit_all(episodes: int = 32, seed: int = 11, log=None) -> dict:
    """Record B and B′, fit on the windows of the first three quarters of the interviews and
    report on the rest (other patients' interviews, as a rule)."""
    from control.interview.heard import fit_hearing_noise
    from twin.perception import HELDOUT_APPEARANCES, TRAIN_APPEARANCES

    data = {c: record(c, episodes, seed + k, log) for k, c in enumerate(("B", "B'"))}
    cut = (3 * episodes) // 4
    split, heard = {}, {}
    for c, (states, readings, hearings) in data.items():
        heard[c] = hearings
        fit_rows = states["row"] < cut
        split[c] = ({k: v[fit_rows] for k, v in states.items()}, {k: v[fit_rows] for k, v in readings.items()},
                    {k: v[~fit_rows] for k, v in states.items()}, {k: v[~fit_rows] for k, v in readings.items()})
    fs, fr, _, _ = split["B"]
    found = (fr["face_confidence"] > pc.FOUND) & fs["look"]
    feats = pc.avert_features(fr["pose"][:, :, 2:5], fr["pose"][:, :, 0:2], found)
    coef = pc.fit_avert(feats[found], fs["averted"][found])
    result = {"format": pc.NOISE_FORMAT, "avert": coef, "episodes": episodes, "fit_episodes": cut, "seed": seed,
              "conditions": {}, "report": {}}
    for c, (fs, fr, hs, hr) in split.items():
        n_look = len(TRAIN_APPEARANCES if c == "B" else HELDOUT_APPEARANCES)
        model = pc.PerceptionNoise.fit(fs, fr, n_look)
        model["audio"] = fit_hearing_noise(heard[c], seed)
        result["conditions"][c] = model
        noise = pc.PerceptionNoise(model)
        rngs = [np.random.default_rng([seed, 99, i]) for i in range(len(hs["look"]))]
        simulated = noise(hs, hs["patient"], rngs)
        result["report"][c] = {"rendered": feature_errors(hs, hr, coef), "noise_model": feature_errors(hs, simulated, coef),
                               "avert_accuracy": avert_accuracy(hs, hr, coef),
                               "heldout_episodes": episodes - cut,
                               "channel_r": {k: v["r"] for k, v in model["channels"].items()},
                               "audio": audio_errors(heard[c])}
    return result


def markdown(result: dict) -> str:
    lines = ["| Condition | Source | Windows with a face | Affect RMSE (AU) / r | Aversion share RMSE / r | "
             "log10 head energy RMSE / r | κ face mean ± SD | ρ(κ face, affect error) | ρ(κ pose, energy error) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for c, rep in result["report"].items():
        for source in ("rendered", "noise_model"):
            e = rep[source]
            lines.append(f"| {c} | {source.replace('_', ' ')} | {e['windows_with_face']}/{e['windows']} | "
                         f"{e['affect_rmse']:.2f} / {e['affect_r']:.2f} | {e['share_rmse']:.2f} / {e['share_r']:.2f} | "
                         f"{e['log10_energy_rmse']:.2f} / {e['log10_energy_r']:.2f} | "
                         f"{e['kappa_face_mean']:.2f} ± {e['kappa_face_sd']:.2f} | "
                         f"{e['kappa_face_affect_error_spearman']:.2f} | {e['kappa_pose_energy_error_spearman']:.2f} |")
    accuracy = ", ".join(f"{c} {rep['avert_accuracy']:.2f}" for c, rep in result["report"].items())
    lines.append("")
    lines.append("| Condition | Answers heard | Onset error (s, median abs) | Pause ratio (median abs log) | "
                 "Rate ratio (median abs log) | κ audio mean | ρ(κ audio, pause + rate error) | AUROC worst quarter |")
    lines.append("|---|---|---|---|---|---|---|---|")
    for c, rep in result["report"].items():
        a = rep["audio"]
        lines.append(f"| {c} | {a['answers']} | {a['onset_error_s_median_abs']:.3f} | {a['pause_log_ratio_median_abs']:.2f} | "
                     f"{a['rate_log_ratio_median_abs']:.2f} | {a['kappa_audio_mean']:.2f} | "
                     f"{a['kappa_error_spearman']:.2f} | {a['kappa_worst_quartile_auroc']:.2f} |")
    lines.append("")
    lines.append(f"Per-frame gaze-aversion read-out accuracy (held-out windows, frames with a face): {accuracy}.")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    from twin.atomic import atomic_write_json

    parser = argparse.ArgumentParser(prog="python -m control.experiments.fit_perception",
                                     description="fit the perception-error model to rendered interviews")
    parser.add_argument("--episodes", type=int, default=32, help="training interviews per condition (default 32)")
    parser.add_argument("--seed", type=int, default=11, help="seed of the interviews (default 11)")
    parser.add_argument("--out", type=Path, default=pc.NOISE_PATH, help="where the model goes (default: the shipped file)")
    args = parser.parse_args(argv)
    if args.episodes < 4:
        parser.error(f"--episodes must be >= 4, got {args.episodes}")
    import torch

    torch.set_num_threads(1)
    result = fit_all(args.episodes, args.seed, log=lambda m: print(m, file=sys.stderr, flush=True))
    atomic_write_json(args.out, result, indent=None)  # 0.8 MB of recorded windows: no indentation
    print(markdown(result))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
