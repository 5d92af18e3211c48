"""The robot hears a patient of the cohort: the text patient's answers to the interview's items
(``dialogue.patient.PatientAgent``: units, pauses, cues), voiced with espeak-ng in the patient's
voice (``control.closed_loop.video.patient_voice``: rate and pitch from its profile), and read
back by the audio analysis (``twin.hearing``): where the pauses are, each boundary's prosodic
end-of-turn cue, and the audio channel's reliability κ.

The simulator's own cue for a boundary (what the event-level interview gives the policy) and the
cue heard in the audio are reported side by side; espeak-ng's intonation follows punctuation, not
the simulator's cue, so the two agree only as far as sentence ends carry falling pitch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from control.closed_loop.video import patient_voice
from control.interview.problem import default_cohort
from dialogue.patient import INTERVIEW_ITEMS, PatientAgent
from twin import hearing


def hear_patient(patient_id: str = "S012", answers: int = 4, seed: int = 0, snr_db: float | None = None,
                 wav_dir: str | Path | None = None) -> dict:
    """The first ``answers`` answers of ``patient_id``'s interview, voiced and heard. Per answer:
    the units, the true and detected pauses (s), the boundary errors (ms), the simulator's and
    the heard cues, κ; and the figures over all answers (``twin.hearing.score``). With ``wav_dir``
    each answer's audio is written there (``answer_01.wav``, ...; existing files are refused)."""
    if not 1 <= int(answers) <= len(INTERVIEW_ITEMS):
        raise ValueError(f"answers must be in 1..{len(INTERVIEW_ITEMS)}, got {answers}")
    if snr_db is not None and not (np.isfinite(snr_db) and -10.0 <= snr_db <= 80.0):
        raise ValueError(f"snr_db must be in -10..80 dB, got {snr_db!r}")
    cohort = default_cohort(276, 0)
    try:
        patient = cohort.get(patient_id)
    except KeyError:
        raise ValueError(f"no patient {patient_id!r} in the cohort (S000..S275)") from None
    if wav_dir is not None:
        wav_dir = Path(wav_dir)
        taken = [wav_dir / f"answer_{k + 1:02d}.wav" for k in range(answers) if (wav_dir / f"answer_{k + 1:02d}.wav").exists()]
        if taken:
            raise ValueError(f"{taken[0]} exists: answers already written there are never overwritten")
    rng = np.random.default_rng([seed, 0xEA5])
    agent = PatientAgent(patient, np.random.default_rng(seed))
    voice = patient_voice(patient.profile)
    records, rows = [], []
    for k, item in enumerate(INTERVIEW_ITEMS[:answers]):
        answer = agent.answer(item)
        samples, truth = hearing.synthesize_answer([u.text for u in answer.units], answer.pauses_s, voice,
                                                   lead_s=0.2, tail_s=0.4)
        if snr_db is not None:
            samples = hearing.add_noise(samples, snr_db, rng)
        heard = hearing.analyse(samples)
        if wav_dir is not None:
            from twin.atomic import atomic_write_bytes
            from twin.video import wav_bytes

            atomic_write_bytes(wav_dir / f"answer_{k + 1:02d}.wav", wav_bytes(samples * 32767.0, hearing.HEARING_RATE))
        match = hearing.match_pauses(truth.pauses, heard.pauses)
        sim_cues = list(answer.pause_cues)
        rows.append({"item": f"{item.instrument} {item.number}", "units": [u.text for u in answer.units],
                     "true_pauses_s": [list(p) for p in truth.pauses], "heard_pauses_s": [list(p) for p in heard.pauses],
                     "boundary_error_ms": [[1000 * (heard.pauses[j][0] - truth.pauses[i][0]),
                                            1000 * (heard.pauses[j][1] - truth.pauses[i][1])]
                                           for i, j in sorted(match.items())],
                     "simulated_cues": sim_cues + [answer.end_cue],
                     "heard_cues": [heard.boundaries[match[i]].cue if i in match else None for i in range(len(sim_cues))]
                     + [heard.boundaries[-1].cue if heard.boundaries else None],
                     "kappa": heard.kappa})
        records.append((truth, heard))
    sim = [c for r in rows for c in r["simulated_cues"]]
    got = [c for r in rows for c in r["heard_cues"]]
    pairs = [(a, b) for a, b in zip(sim, got) if b is not None]
    agreement = float(np.corrcoef(*zip(*pairs))[0, 1]) if len(pairs) > 2 and np.ptp([p[1] for p in pairs]) > 0 \
        and np.ptp([p[0] for p in pairs]) > 0 else None
    return {"patient": patient_id, "voice": voice, "answers": rows, "figures": hearing.score(records),
            "cue_correlation_simulated_vs_heard": agreement, "snr_db": snr_db, "seed": seed}


def markdown(result: dict) -> str:
    noise = "" if result["snr_db"] is None else f", noise at {result['snr_db']:g} dB SNR"
    lines = [f"Patient {result['patient']} (espeak-ng rate {result['voice']['rate_wpm']} wpm, pitch "
             f"{result['voice']['pitch']}){noise}",
             "", "| item | units | pauses true → heard (s) | cues simulated / heard | κ |", "|---|---|---|---|---|"]
    for r in result["answers"]:
        pauses = "; ".join(f"{t[0]:.2f}–{t[1]:.2f}" for t in r["true_pauses_s"]) or "none"
        heard = "; ".join(f"{t[0]:.2f}–{t[1]:.2f}" for t in r["heard_pauses_s"]) or "none"
        cues = ", ".join(f"{a:.2f}/{'—' if b is None else f'{b:.2f}'}" for a, b in zip(r["simulated_cues"], r["heard_cues"]))
        lines.append(f"| {r['item']} | {len(r['units'])} | {pauses} → {heard} | {cues} | {r['kappa']:.2f} |")
    f = result["figures"]

    def ms(v):
        return "n/a" if v is None or not np.isfinite(v) else f"{v:.0f} ms"

    miss = "n/a" if not np.isfinite(f["miss_rate"]) else f"{f['miss_rate']:.2f}"
    lines += ["", f"pauses: {f['true_pauses']} true, {f['detected_pauses']} heard; boundary error median "
                  f"{ms(f['boundary_err_median_ms'])}, 90th percentile {ms(f['boundary_err_p90_ms'])}; "
                  f"miss rate {miss}; κ mean {f['kappa_mean']:.2f}"]
    c = result["cue_correlation_simulated_vs_heard"]
    lines.append(f"simulated vs heard end-of-turn cue: r = {'n/a' if c is None else f'{c:.2f}'}")
    return "\n".join(lines) + "\n"
