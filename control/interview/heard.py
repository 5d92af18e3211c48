"""Speech perceived in the loop: the robot hears each answer the patient gives, voiced by espeak-ng.

In the rendered conditions (B, B′) a ``Hearer`` set on the batched core (``core.hear``) voices
what the robot heard of each answer and reads its audio features from the signal
(``twin.hearing.analyse``) instead of the patient model's numbers:

* the words are the answer bank's answer (``answer_bank.unit_texts``), in the units the patient
  spoke, up to the unit after which the robot took the turn;
* the voice is one of ``twin.hearing``'s voice sets (B: the set its thresholds were tuned on; B′:
  the held-out set), one per patient, at an espeak-ng rate set from the patient's own speech
  rate; each unit's audio is synthesised once per (answer, units, voice) and cached, so a swap
  pays espeak-ng once per answer it meets;
* the signal is the units joined by the patient's own pauses of that turn, after its onset
  latency, in room noise at ``SNR_DB``;
* read from it: the onset (the first speech), the mean pause between detected speech segments,
  the speech rate (the heard syllables over the detected speech time), the speech window (each
  detected segment's length, the pause after it and its end-of-turn cue) and the audio channel's
  κ (``Hearing.kappa``).

What stays the patient model's: the turn's mechanics (when the robot's rule takes the turn reads
the model's cues and pauses: the voicing comes after the turn, as the robot hears it), the pitch
variability (espeak-ng cannot voice the patient's own prosody) and the answer confidence (the
interpreter's reading of the words, in every condition).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from control.interview import problem as pr
from control.interview.spaces import SPEECH_DURATION_MAX_S, SPEECH_PAUSE_MAX_S, SPEECH_UNITS

SNR_DB = 25.0  # room noise under the answer (a quiet consulting room; assumption)
STREAM = 0x5EA4  # entropy beside a sub-environment's seed for the noise draws
TAIL_S = 0.3  # silence after the last heard unit (the robot has taken the turn)
WPM_PER_SPS = 60.0 / 1.45  # espeak-ng words a minute for a syllable rate (1.45 syllables a word; assumption)


class Hearer:
    """The hook ``InterviewCore.hear`` (see the module docstring). ``split``: "train" (B) or
    "heldout" (B′) voices. Only sub-environments' first episodes are heard (as in
    ``perceived.Perceiver``)."""

    def __init__(self, split: str = "train", snr_db: float = SNR_DB, first_only: bool = True, cache_dir=None):
        from twin.hearing import VOICE_SETS
        from twin.video import espeak_exe

        if split not in VOICE_SETS:
            raise ValueError(f"unknown voice set {split!r}; use {', '.join(VOICE_SETS)}")
        if espeak_exe() is None:
            raise RuntimeError("speech perception needs espeak-ng: install it (e.g. apt-get install espeak-ng)")
        self.split, self.snr_db, self.first_only = split, float(snr_db), bool(first_only)
        self.voices = VOICE_SETS[split]
        self._units: dict[tuple, list[np.ndarray]] = {}
        # optional on-disk cache shared by processes (a swap's workers meet the same answers)
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        self.answers = 0
        self.synthesised = 0
        self.records: list[tuple] | None = None  # set to a list to keep (truth, heard) per answer

    def voice(self, patient: int, rate_sps: float) -> dict:
        """The patient's voice: a voice and pitch of the set by patient, the rate from its own."""
        names, pitches = self.voices["voices"], self.voices["pitches"]
        lo, hi = min(self.voices["rates"]), max(self.voices["rates"])
        wpm = int(round(np.clip(rate_sps * WPM_PER_SPS, 0.8 * lo, 1.2 * hi) / 10.0) * 10)
        return {"voice": names[patient % len(names)], "rate_wpm": wpm,
                "pitch": int(pitches[(patient // len(names)) % len(pitches)])}

    def _unit_audio(self, cell: int, entry: int, n_units: int, voice: dict) -> list[np.ndarray]:
        from control.interview.answer_bank import unit_texts
        from twin.hearing import HEARING_RATE, synthesize_answer

        key = (cell, entry, n_units, voice["voice"], voice["rate_wpm"], voice["pitch"])
        if key in self._units:
            return self._units[key]
        path = None
        if self.cache_dir is not None:
            name = "_".join(str(k) for k in key).replace("+", "p")
            path = self.cache_dir / f"{name}.npz"
            try:
                with np.load(path) as z:
                    self._units[key] = [_from_pcm(z[f"u{k}"]) for k in range(int(z["n"]))]
                return self._units[key]
            except (OSError, KeyError, ValueError):
                pass  # absent or unreadable: voiced again (and rewritten)
        texts = unit_texts(cell, entry, n_units)
        samples, truth = synthesize_answer(texts, [0.0] * (len(texts) - 1), voice, HEARING_RATE)
        # 16-bit PCM, as a sound card gives it, whether voiced now or read from the cache: the
        # same readings either way
        pcm = [_to_pcm(samples[int(round(a * HEARING_RATE)):int(round(b * HEARING_RATE))]) for a, b in truth.segments]
        units = [_from_pcm(u) for u in pcm]
        self._units[key] = units
        self.synthesised += len(texts)
        if path is not None:
            import io

            from twin.atomic import atomic_write_bytes

            buffer = io.BytesIO()
            np.savez_compressed(buffer, n=len(pcm), **{f"u{k}": u for k, u in enumerate(pcm)})
            atomic_write_bytes(path, buffer.getvalue())
        return units

    def hear(self, rng: np.random.Generator, units: list[np.ndarray], syllables: np.ndarray, onset_s: float,
             pauses_s: np.ndarray) -> dict:
        """One answer's audio features from its heard units (see the module docstring)."""
        from twin.hearing import HEARING_RATE, add_noise, analyse

        rate = HEARING_RATE
        pieces = [np.zeros(int(round(onset_s * rate)), np.float32)]
        for k, unit in enumerate(units):
            pieces.append(unit)
            gap = pauses_s[k] if k < len(units) - 1 else TAIL_S
            pieces.append(np.zeros(int(round(gap * rate)), np.float32))
        signal = add_noise(np.concatenate(pieces), self.snr_db, rng)
        heard = analyse(signal, rate)
        self.answers += 1
        speech = np.zeros((SPEECH_UNITS, 4))
        if not heard.speech:
            return {"onset": math.nan, "mean_pause": math.nan, "rate": math.nan, "kappa": 0.0, "speech": speech}
        talk_s = sum(b - a for a, b in heard.speech)
        pauses = [b - a for a, b in heard.pauses]
        for k, (a, b) in enumerate(heard.speech[:SPEECH_UNITS]):
            after = heard.pauses[k][1] - heard.pauses[k][0] if k < len(heard.pauses) else 0.0
            cue = heard.boundaries[k].cue if k < len(heard.boundaries) else 0.5
            speech[k] = (min((b - a) / SPEECH_DURATION_MAX_S, 1.0), min(after / SPEECH_PAUSE_MAX_S, 1.0),
                         float(np.clip(cue, 0.0, 1.0)), 1.0)
        return {"onset": heard.speech[0][0], "mean_pause": float(np.mean(pauses)) if pauses else math.nan,
                "rate": float(syllables.sum() / talk_s) if talk_s > 0 else math.nan,
                "kappa": float(np.clip(heard.kappa, 0.0, 1.0)), "speech": speech}

    def __call__(self, core, rows: np.ndarray, exchange: dict) -> dict | None:
        """Per heard row: onset, mean pause, rate, κ and the speech window, from the voiced answer
        of ``exchange`` (the batched core's per-row arrays: cell, entry, K, heard, onset, pauses,
        syllables, rate)."""
        keep = pr.perceived_rows(core, rows, self.first_only)
        if not keep.any():
            return None
        out = {"keep": keep, "onset": np.full(len(rows), np.nan), "mean_pause": np.full(len(rows), np.nan),
               "rate": np.full(len(rows), np.nan), "kappa": np.zeros(len(rows)),
               "speech": np.zeros((len(rows), SPEECH_UNITS, 4))}
        for j in np.flatnonzero(keep):
            i = int(rows[j])
            heard_units = int(exchange["heard"][j])
            voice = self.voice(int(core.patient[i]), float(exchange["patient_rate"][j]))
            units = self._unit_audio(int(exchange["cell"][j]), int(exchange["entry"][j]), int(exchange["units"][j]),
                                     voice)[:heard_units]
            g = np.random.default_rng([int(core.seeds[i]), int(core.episodes[i]), int(core.t[i]),
                                       int(exchange["exchange"]), STREAM])
            r = self.hear(g, units, exchange["syllables"][j][:heard_units], float(exchange["onset"][j]),
                          exchange["pauses"][j])
            for key in ("onset", "mean_pause", "rate", "kappa"):
                out[key][j] = r[key]
            out["speech"][j] = r["speech"]
            if self.records is not None:
                self.records.append((int(core.patient[i]), float(exchange["onset"][j]),
                                     float(exchange["mean_pause_true"][j]), float(exchange["rate_true"][j]),
                                     r["onset"], r["mean_pause"], r["rate"], r["kappa"]))
        return out


def _to_pcm(x: np.ndarray) -> np.ndarray:
    return np.round(np.clip(x, -1.0, 1.0) * 32767.0).astype(np.int16)


def _from_pcm(x: np.ndarray) -> np.ndarray:
    return (np.asarray(x, np.int16).astype(np.float32) / 32767.0).astype(np.float32)


AUDIO_FORMAT = "ameca-sim/hearing-noise/1"
MAX_AUDIO_RECORDS = 2000


def fit_hearing_noise(records: list[tuple], seed: int = 0) -> dict:
    """The audio part of the perception-error model from (patient, true onset, true mean pause,
    true rate, heard onset, heard mean pause, heard rate, κ) per answer: each answer's onset
    error (s), pause and rate ratios (log) and κ, kept together (at most ``MAX_AUDIO_RECORDS``)."""
    rows = []
    for _, onset, pause, rate, h_onset, h_pause, h_rate, kappa in records:
        d_onset = h_onset - onset if math.isfinite(h_onset) else 0.0
        r_pause = math.log(h_pause / pause) if math.isfinite(h_pause) and math.isfinite(pause) and pause > 0 \
            and h_pause > 0 else math.nan
        r_rate = math.log(h_rate / rate) if math.isfinite(h_rate) and math.isfinite(rate) and rate > 0 \
            and h_rate > 0 else 0.0
        rows.append((d_onset, r_pause, r_rate, kappa))
    if len(rows) < 20:
        raise ValueError(f"too few heard answers to fit the audio error model ({len(rows)})")
    g = np.random.default_rng([seed, 0xA0D1])
    keep = np.sort(g.choice(len(rows), size=min(MAX_AUDIO_RECORDS, len(rows)), replace=False))
    arr = np.asarray(rows, float)[keep]
    return {"format": AUDIO_FORMAT, "answers": int(len(rows)),
            "records": [[round(float(v), 4) if math.isfinite(v) else None for v in r] for r in arr]}


class NoiseHearer:
    """The audio part of B-noise: each answer's onset, mean pause, rate and audio κ moved by one
    heard answer's errors (drawn whole, so κ comes with its errors), fitted to B's hearings
    (``fit_hearing_noise``). The speech window keeps the model's."""

    def __init__(self, model: dict, first_only: bool = True):
        recs = model["records"]
        self.records = np.array([[np.nan if v is None else v for v in r] for r in recs], float)
        if self.records.ndim != 2 or self.records.shape[1] != 4 or not len(self.records):
            raise ValueError("the audio error model needs records of (onset error, log pause ratio, log rate ratio, κ)")
        self.first_only = bool(first_only)

    def __call__(self, core, rows: np.ndarray, exchange: dict) -> dict | None:
        keep = pr.perceived_rows(core, rows, self.first_only)
        if not keep.any():
            return None
        pick = np.array([np.random.default_rng([int(core.seeds[i]), int(core.episodes[i]), int(core.t[i]),
                                                int(exchange["exchange"]), STREAM]).integers(len(self.records))
                         for i in rows])
        r = self.records[pick]
        pause = exchange["mean_pause_true"] * np.exp(np.where(np.isnan(r[:, 1]), 0.0, r[:, 1]))
        return {"keep": keep, "onset": np.maximum(exchange["onset"] + r[:, 0], 0.0),
                "mean_pause": np.where(np.isnan(r[:, 1]), np.nan, pause),
                "rate": exchange["rate_true"] * np.exp(r[:, 2]), "kappa": np.clip(r[:, 3], 0.0, 1.0), "speech": None}
