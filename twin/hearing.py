"""The robot hears the patient: espeak-ng answers in the patient's voice, and what audio analysis
recovers from them (pauses, pitch, an end-of-turn cue and the channel's reliability κ).

``synthesize_answer`` voices each unit of an answer (a short phrase) with espeak-ng, trims the
unit's own silence by an amplitude threshold on the clean signal, and joins the units with
exactly the given pauses, so the true speech and pause boundaries are known. ``analyse`` works
on any mono signal, with numpy only:

* voice activity from the log-energy of 25 ms frames (10 ms hop) against an adaptive noise
  floor, with hysteresis (two thresholds), a hangover of ``MIN_PAUSE_S`` (shorter silences, such
  as stop-consonant closures, are not pauses), a minimum speech length, and boundaries refined to
  the sample on a 5 ms energy envelope;
* F0 per frame by YIN (the cumulative-mean-normalised difference function, 60–400 Hz), with a
  voicing probability of 1 − the YIN dip;
* at each pause and at the end of the answer, the pitch and energy contour of the last
  ``CONTOUR_S`` of speech (slopes in semitones/s and dB/s, final pitch relative to the speaker's
  median so far) and an end-of-turn cue in [0, 1] from them;
* κ, the audio channel's reliability: the mean voicing probability over speech frames times a
  factor of the speech-to-noise-floor ratio.

``python -m twin.hearing evaluate`` scores it against the synthesis truth on a TRAIN voice set
(the one the thresholds and weights were set on) and a HELD-OUT one, clean and with noise.
"""

from __future__ import annotations

import math
import re
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from twin.atomic import atomic_write_json
from twin.video import espeak, espeak_exe

HEARING_RATE = 16000  # Hz: what the analysis is tuned at; other rates work (frames are in seconds)

# --- synthesis ----------------------------------------------------------------------------------

VOICE_KEYS = ("voice", "rate_wpm", "pitch", "amplitude")
DEFAULT_VOICE = {"voice": "en+f2", "rate_wpm": 150, "pitch": 50}  # twin.video's patient voice
TRIM_FRACTION = 0.01  # a unit's speech is where |x| ≥ 1 % of its peak (−40 dB) (assumption)
_VOICE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_+\-]*$")
_MISSING = "espeak-ng is not installed: install it (e.g. apt-get install espeak-ng) to synthesise answers"


@dataclass(frozen=True)
class AnswerTruth:
    """Where each unit's speech lies in the synthesised answer (seconds from its first sample)."""

    units: tuple[str, ...]
    segments: tuple[tuple[float, float], ...]  # (start_s, end_s) of each unit's trimmed speech
    duration_s: float
    sample_rate: int

    @property
    def pauses(self) -> tuple[tuple[float, float], ...]:
        """The true pauses: from one unit's speech end to the next unit's speech start."""
        return tuple((a[1], b[0]) for a, b in zip(self.segments, self.segments[1:]))

    @property
    def sentence_final(self) -> tuple[bool, ...]:
        """Whether each unit ends a sentence ('.' or '!'); a ',' leaves the phrase unfinished."""
        return tuple(u.rstrip().endswith((".", "!")) for u in self.units)


def _check_voice(voice: dict | None) -> dict:
    voice = dict(DEFAULT_VOICE if voice is None else voice)
    unknown = sorted(set(voice) - set(VOICE_KEYS))
    if unknown:
        raise ValueError(f"unknown voice keys {unknown}; known: {list(VOICE_KEYS)}")
    out = {**DEFAULT_VOICE, **voice}
    if not isinstance(out["voice"], str) or not _VOICE_NAME.match(out["voice"]):
        raise ValueError(f"voice must be an espeak-ng voice name such as 'en+f2', got {out['voice']!r}")
    for key, lo, hi in (("rate_wpm", 80, 450), ("pitch", 0, 99), ("amplitude", 0, 200)):
        if key not in out:
            continue
        value = out[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or not lo <= value <= hi:
            raise ValueError(f"voice {key} must be a number in [{lo}, {hi}], got {value!r}")
        out[key] = int(round(value))
    return out


def _voice_unit(exe: str, text: str, voice: dict, wav: Path, sample_rate: int) -> np.ndarray:
    return espeak(exe, text, voice, wav, sample_rate) / np.float32(32768.0)


def _trim(samples: np.ndarray) -> np.ndarray:
    """The clean unit without its leading and trailing silence (the truth's definition of speech)."""
    peak = float(np.max(np.abs(samples))) if samples.size else 0.0
    if peak <= 0:
        return samples[:0]
    loud = np.flatnonzero(np.abs(samples) >= TRIM_FRACTION * peak)
    return samples[loud[0]:loud[-1] + 1]


def synthesize_answer(units: Sequence[str], pauses_s: Sequence[float], voice: dict | None = None,
                      sample_rate: int = HEARING_RATE, *, lead_s: float = 0.0,
                      tail_s: float = 0.0) -> tuple[np.ndarray, AnswerTruth]:
    """One answer: each unit voiced by espeak-ng (``voice`` keys: ``voice``, ``rate_wpm``,
    ``pitch`` 0-99, ``amplitude`` 0-200), trimmed, and joined with exactly ``pauses_s`` of
    silence (``lead_s`` / ``tail_s`` of silence before and after). Returns float32 samples in
    [-1, 1] at ``sample_rate`` and the truth."""
    if isinstance(units, str) or not isinstance(units, Sequence) or len(units) == 0:
        raise ValueError("units must be a non-empty sequence of text strings")
    texts = []
    for k, unit in enumerate(units):
        if not isinstance(unit, str) or not " ".join(unit.split()):
            raise ValueError(f"unit {k} has empty text: {unit!r}")
        texts.append(" ".join(unit.split()))
    pauses = list(pauses_s)
    if len(pauses) != len(texts) - 1:
        raise ValueError(f"need len(pauses_s) == len(units) - 1 = {len(texts) - 1}, got {len(pauses)}")
    for name, value in [*((f"pauses_s[{k}]", p) for k, p in enumerate(pauses)), ("lead_s", lead_s),
                        ("tail_s", tail_s)]:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
                or not math.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be a finite number of seconds >= 0, got {value!r}")
    if isinstance(sample_rate, bool) or not isinstance(sample_rate, (int, np.integer)) \
            or not 8000 <= sample_rate <= 48000:
        raise ValueError(f"sample_rate must be an integer in [8000, 48000] Hz, got {sample_rate!r}")
    voice = _check_voice(voice)
    exe = espeak_exe()
    if exe is None:
        raise RuntimeError(_MISSING)
    pieces, segments = [np.zeros(int(round(lead_s * sample_rate)), np.float32)], []
    at = pieces[0].size
    with tempfile.TemporaryDirectory(prefix="ameca-hearing-") as tmp:
        wav = Path(tmp) / "unit.wav"
        for k, text in enumerate(texts):
            speech = _trim(_voice_unit(exe, text, voice, wav, int(sample_rate)))
            if speech.size == 0:
                raise RuntimeError(f"espeak-ng produced silence for unit {k} ({text[:40]!r})")
            pieces.append(speech.astype(np.float32))
            segments.append((at / sample_rate, (at + speech.size) / sample_rate))
            at += speech.size
            gap = int(round((pauses[k] if k < len(pauses) else tail_s) * sample_rate))
            pieces.append(np.zeros(gap, np.float32))
            at += gap
    samples = np.concatenate(pieces)
    return samples, AnswerTruth(tuple(texts), tuple(segments), samples.size / sample_rate, int(sample_rate))


def add_noise(samples: np.ndarray, snr_db: float, rng: np.random.Generator) -> np.ndarray:
    """``samples`` plus white Gaussian noise at ``snr_db`` below the active speech level (the mean
    power of the 10 ms blocks within 40 dB of the loudest one, a crude ITU-T P.56 level
    (assumption)). ``rng`` is the caller's generator: nothing here draws from global state."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    if not math.isfinite(snr_db):
        raise ValueError(f"snr_db must be finite, got {snr_db!r}")
    x = np.asarray(samples, dtype=np.float64)
    n = max(1, x.size // 160)
    blocks = np.mean(x[:n * 160].reshape(n, -1) ** 2, axis=1) if x.size >= 160 else np.array([np.mean(x ** 2)])
    active = blocks[blocks >= blocks.max() * 1e-4] if blocks.max() > 0 else blocks
    power = float(active.mean()) if active.size else 0.0
    noise = rng.standard_normal(x.size) * math.sqrt(power / 10 ** (snr_db / 10))
    return (x + noise).astype(np.float32)


# --- analysis -----------------------------------------------------------------------------------

FRAME_S = 0.025
HOP_S = 0.010
MIN_PAUSE_S = 0.15   # a silence shorter than this is held as speech (hangover): stop closures are 30-120 ms
MIN_SPEECH_S = 0.08  # a speech island shorter than this is dropped (clicks, noise bursts)
F0_MIN, F0_MAX = 60.0, 400.0
CONTOUR_S = 0.30     # the speech before a boundary whose contour is read (assumption)
FINAL_S = 0.05       # the final pitch is the mean over the last 50 ms of voiced frames (assumption)
# Voice activity thresholds (dB): set on the TRAIN voices (clean and at 20 dB SNR).
HIGH_DB, LOW_DB = 10.0, 3.0      # above the noise floor: enter speech / stay in speech (hysteresis)
REL_HIGH_DB, REL_LOW_DB = 40.0, 50.0  # ... and never below the loud-speech level minus these
FLOOR_RISE_DB_S = 2.0  # how fast the noise floor may climb back after a low (minimum tracking) (assumption)
ENVELOPE_S = 0.005     # the envelope that refines boundaries to the sample
YIN_DIP = 0.2          # YIN's absolute threshold for the first dip (de Cheveigné & Kawahara use 0.1-0.2)
VOICED_P = 0.6         # a frame is voiced where 1 − dip ≥ this (set on the TRAIN voices)
MIN_VOICED_FRAMES = 3  # a voiced stretch lasts at least 30 ms (assumption)
LOWPASS_HZ = 1000.0    # pitch is tracked on the signal low-passed here (keeps ≥ 2 harmonics of 400 Hz)
OCTAVE_ST = 7.0        # voiced frames this far from the window's median pitch are dropped as octave errors
# End-of-turn cue: logistic(CUE_BIAS + Σ weight · feature / scale). The signs are the known
# correlates of turn ends in English (falling pitch, falling energy, low final pitch). The sizes
# and the bias are assumptions set by hand on the TRAIN voices (not fitted, never tuned on
# HELD-OUT): there the final pitch separated sentence ends from commas best (about −4 st vs 0 st,
# the midpoint near −1.8 st), the pitch slope less (about −8 vs +5 st/s), and the energy slope
# not at all (espeak-ng's formant voices end commas and sentences alike), so energy keeps a small
# weight on the strength of human speech alone.
CUE_BIAS = -1.8
CUE_WEIGHTS = {"pitch_slope_st_s": (-1.0, 10.0),     # (weight, scale): a 10 st/s fall adds 1
               "energy_slope_db_s": (-0.25, 40.0),   # a 40 dB/s fall adds 0.25
               "final_pitch_st": (-2.0, 2.0)}        # ending 2 st below the median adds 2
SNR_FLOOR_DB, SNR_FULL_DB = 5.0, 30.0  # κ's SNR factor rises from 0 to 1 between these (assumption)


@dataclass(frozen=True)
class Boundary:
    """The contour of the last ``CONTOUR_S`` of speech before a pause or the end of the answer."""

    time_s: float               # where the speech before it ends
    kind: str                   # "pause" or "end"
    pitch_slope_st_s: float     # nan where too few voiced frames
    energy_slope_db_s: float
    final_pitch_st: float       # relative to the speaker's median F0 up to this boundary
    voiced_frames: int
    cue: float                  # end-of-turn cue in [0, 1]


@dataclass(frozen=True)
class Hearing:
    """What ``analyse`` recovers from a signal. Frame arrays are per 10 ms hop, at ``frame_times``."""

    sample_rate: int
    duration_s: float
    frame_times: np.ndarray = field(repr=False)
    energy_db: np.ndarray = field(repr=False)       # frame log-energy, dB re the signal's peak²
    noise_floor_db: np.ndarray = field(repr=False)
    is_speech: np.ndarray = field(repr=False)
    f0_hz: np.ndarray = field(repr=False)           # nan where unvoiced or not speech
    voicing: np.ndarray = field(repr=False)         # 1 − YIN dip, in [0, 1]
    speech: tuple[tuple[float, float], ...]
    pauses: tuple[tuple[float, float], ...]         # between speech segments only
    boundaries: tuple[Boundary, ...]                # one per pause, then the end of the answer
    median_f0_hz: float
    voiced_share: float                             # voiced frames / speech frames
    snr_db: float
    kappa: float

    def summary(self) -> dict:
        return {"speech": [list(s) for s in self.speech], "pauses": [list(p) for p in self.pauses],
                "boundaries": [asdict(b) for b in self.boundaries], "median_f0_hz": self.median_f0_hz,
                "voiced_share": self.voiced_share, "snr_db": self.snr_db, "kappa": self.kappa}


def _db(power: np.ndarray) -> np.ndarray:
    return 10.0 * np.log10(power + 1e-10)  # −100 dB re peak²: digital silence stays finite


def _runs(mask: np.ndarray) -> list[list[int]]:
    """[first, last] index of each run of True."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return [[int(a), int(b) - 1] for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1))]


def _noise_floor(energy: np.ndarray, hop_s: float) -> np.ndarray:
    """Minimum tracking, both ways: a tracker drops at once to a quieter frame and climbs back
    slowly, so it follows the pauses and not the speech; running it forwards and backwards and
    taking the lower keeps the floor at a speech offset that of the pause after it (the analysis
    is of a whole answer). Smoothed by a 3-frame median; started at the 5th percentile."""
    padded = np.pad(energy, 1, mode="edge")
    smooth = np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), axis=0)
    start, rise = float(np.percentile(smooth, 5)), FLOOR_RISE_DB_S * hop_s

    def track(values):
        out, level = np.empty_like(values), start
        for i, e in enumerate(values):
            level = min(float(e), level + rise)
            out[i] = level
        return out

    return np.minimum(track(smooth), track(smooth[::-1])[::-1])


def _lowpass(x: np.ndarray, rate: int, cutoff: float) -> np.ndarray:
    size = 1 << max(1, int(math.ceil(math.log2(max(x.size, 2)))))  # a power of two: pocketfft is slow on primes
    spectrum = np.fft.rfft(x, size)
    f = np.fft.rfftfreq(size, 1.0 / rate)
    spectrum *= np.clip((1.5 * cutoff - f) / (0.5 * cutoff), 0.0, 1.0)  # linear taper to 1.5 × cutoff
    return np.fft.irfft(spectrum, size)[:x.size]


def _yin(x: np.ndarray, rate: int, centres: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """F0 (Hz) and 1 − the YIN dip per frame centre (sample index), vectorised over frames."""
    tau_min, tau_max = int(rate // F0_MAX), int(math.ceil(rate / F0_MIN))
    span = window + tau_max + 1
    pad = span
    xp = np.pad(x, (pad, pad))
    starts = centres - span // 2 + pad
    seg = np.lib.stride_tricks.sliding_window_view(xp, span)[starts]  # (frames, span)
    nfft = 1 << int(math.ceil(math.log2(window + span)))
    head = np.fft.rfft(seg[:, :window], nfft)
    full = np.fft.rfft(seg, nfft)
    r = np.fft.irfft(np.conj(head) * full, nfft)[:, :tau_max + 2]       # Σ x_j x_{j+τ}, j < window
    c = np.concatenate((np.zeros((seg.shape[0], 1)), np.cumsum(seg ** 2, axis=1)), axis=1)
    taus = np.arange(tau_max + 2)
    e_tau = c[:, taus + window] - c[:, taus]
    d = np.maximum(c[:, [window]] + e_tau - 2.0 * r, 0.0)
    cum = np.cumsum(d[:, 1:], axis=1)
    dn = np.ones_like(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        dn[:, 1:] = np.where(cum > 1e-12 * (c[:, [window]] + 1e-30), d[:, 1:] * taus[1:] / cum, 1.0)
    inner = dn[:, tau_min:tau_max + 1]
    left, mid, right = dn[:, tau_min - 1:tau_max], inner, dn[:, tau_min + 1:tau_max + 2]
    dips = (mid <= left) & (mid < right) & (mid < YIN_DIP)
    has = dips.any(axis=1)
    pick = np.where(has, np.argmax(dips, axis=1), np.argmin(inner, axis=1)) + tau_min
    rows = np.arange(dn.shape[0])
    a, b, cc = dn[rows, pick - 1], dn[rows, pick], dn[rows, pick + 1]
    denom = a - 2 * b + cc
    shift = np.where(np.abs(denom) > 1e-12, np.clip(0.5 * (a - cc) / np.where(denom == 0, 1, denom), -1, 1), 0.0)
    best = np.clip(b - 0.25 * (a - cc) * shift, 0.0, None)
    return rate / (pick + shift), np.clip(1.0 - best, 0.0, 1.0)


def _slope(t: np.ndarray, y: np.ndarray, w: np.ndarray | None = None) -> float:
    if t.size < 2 or np.ptp(t) <= 0:
        return float("nan")
    w = np.ones_like(t) if w is None else w
    tm, ym = np.average(t, weights=w), np.average(y, weights=w)
    return float(np.sum(w * (t - tm) * (y - ym)) / np.sum(w * (t - tm) ** 2))


def end_of_turn_cue(pitch_slope_st_s: float, energy_slope_db_s: float, final_pitch_st: float) -> float:
    """Logistic of the weighted contour (``CUE_WEIGHTS``); a missing feature contributes 0."""
    z = CUE_BIAS
    for value, (weight, scale) in zip((pitch_slope_st_s, energy_slope_db_s, final_pitch_st),
                                      CUE_WEIGHTS.values()):
        if math.isfinite(value):
            z += weight * float(np.clip(value / scale, -3.0, 3.0))  # one wild feature cannot decide alone
    return 1.0 / (1.0 + math.exp(-z))


def _contour(end_s: float, kind: str, times, energy, speech, f0, voicing, voiced) -> Boundary:
    before = voiced & (times <= end_s)
    median = float(np.median(f0[before])) if before.any() else float("nan")
    win = (times >= end_s - CONTOUR_S) & (times <= end_s) & speech
    v = win & voiced
    t, st, w = times[v], 12.0 * np.log2(f0[v] / median) if math.isfinite(median) else np.array([]), voicing[v]
    if st.size:
        keep = np.abs(st - np.median(st)) <= OCTAVE_ST
        t, st, w = t[keep], st[keep], w[keep]
    slope = _slope(t, st, w) if t.size >= 4 else float("nan")
    final = float(np.average(st[t >= t[-1] - FINAL_S], weights=w[t >= t[-1] - FINAL_S])) if t.size else float("nan")
    full = win & (times <= end_s - FRAME_S / 2)  # frames wholly inside the speech
    e_slope = _slope(times[full], energy[full]) if full.sum() >= 4 else float("nan")
    return Boundary(float(end_s), kind, slope, e_slope, final, int(t.size), end_of_turn_cue(slope, e_slope, final))


def analyse(samples: np.ndarray, sample_rate: int = HEARING_RATE, *, min_pause_s: float = MIN_PAUSE_S,
            min_speech_s: float = MIN_SPEECH_S) -> Hearing:
    """Voice activity, pitch, boundary contours, end-of-turn cues and κ of a mono signal (any
    scale: energies are relative to its peak)."""
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"samples must be 1-D (mono), got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("samples contain non-finite values")
    if isinstance(sample_rate, bool) or not isinstance(sample_rate, (int, np.integer)) or sample_rate < 2 * F0_MAX * 5:
        raise ValueError(f"sample_rate must be an integer >= {int(10 * F0_MAX)} Hz, got {sample_rate!r}")
    for name, value in (("min_pause_s", min_pause_s), ("min_speech_s", min_speech_s)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 <= value <= 10):
            raise ValueError(f"{name} must be a number of seconds in [0, 10], got {value!r}")
    rate = int(sample_rate)
    length, hop = int(round(FRAME_S * rate)), int(round(HOP_S * rate))
    n = max(1, int(math.ceil(max(x.size - length, 0) / hop)) + 1)
    times = (np.arange(n) * hop + length / 2) / rate
    peak = float(np.max(np.abs(x))) if x.size else 0.0
    empty = np.zeros(n)
    if peak <= 0:
        return Hearing(rate, x.size / rate, times, np.full(n, -100.0), np.full(n, -100.0), empty.astype(bool),
                       np.full(n, np.nan), empty, (), (), (), float("nan"), 0.0, 0.0, 0.0)
    y = x / peak
    frames = np.lib.stride_tricks.sliding_window_view(np.pad(y, (0, (n - 1) * hop + length - y.size)), length)[::hop]
    energy = _db(np.mean(frames ** 2, axis=1))
    floor = _noise_floor(energy, HOP_S)
    ref = float(np.percentile(energy, 95))
    high = np.maximum(floor + HIGH_DB, ref - REL_HIGH_DB)
    low = np.maximum(floor + LOW_DB, ref - REL_LOW_DB)

    # Hysteresis: speech starts in a run above the low threshold that reaches the high one; a
    # weaker run (a release burst, a final fricative) joins speech less than min_pause_s away.
    runs = _runs(energy > low)
    strong = [bool(np.any(energy[a:b + 1] > high[a:b + 1])) for a, b in runs]
    # The silence between runs [.., b] and [a, ..] is about (a − b − 1) hops + a frame long.
    def gap_s(b: int, a: int) -> float:
        return ((a - b - 1) * hop + length) / rate

    gap = [gap_s(runs[k][1], runs[k + 1][0]) for k in range(len(runs) - 1)]
    changed = True
    while changed:  # spread "speech" to neighbouring weak runs, both ways, until nothing changes
        changed = False
        for k, g in enumerate(gap):
            if g < min_pause_s and strong[k] != strong[k + 1]:
                strong[k] = strong[k + 1] = changed = True
    # Hangover: silences shorter than min_pause_s stay speech.
    segs = []
    for (a, b), keep in zip(runs, strong):
        if not keep:
            continue
        if segs and gap_s(segs[-1][1], a) < min_pause_s:
            segs[-1][1] = b
        else:
            segs.append([a, b])
    # Refine each boundary to the sample on a centred 5 ms energy envelope against the frame's low threshold.
    half = max(1, int(round(ENVELOPE_S * rate / 2)))
    c = np.concatenate(([0.0], np.cumsum(y ** 2)))
    idx = np.arange(y.size)
    lo_i, hi_i = np.clip(idx - half, 0, y.size), np.clip(idx + half, 0, y.size)
    env = _db((c[hi_i] - c[lo_i]) / (2 * half))
    refined = []
    for a, b in segs:
        s0, s1 = max(0, a * hop - length), min(y.size, a * hop + length + hop)
        above = np.flatnonzero(env[s0:s1] > low[a])
        start = s0 + above[0] if above.size else a * hop + length // 2
        e0, e1 = max(0, b * hop - hop), min(y.size, b * hop + 2 * length)
        above = np.flatnonzero(env[e0:e1] > low[b])
        end = e0 + above[-1] + 1 if above.size else b * hop + length // 2
        if refined and (start - refined[-1][1]) / rate < min_pause_s:
            refined[-1][1] = max(refined[-1][1], end)
        elif end > start:
            refined.append([start, end])
    speech = tuple((float(s / rate), float(e / rate)) for s, e in refined if (e - s) / rate >= min_speech_s)
    is_speech = np.zeros(n, bool)
    for s, e in speech:
        is_speech |= (times >= s) & (times <= e)
    pauses = tuple((a[1], b[0]) for a, b in zip(speech, speech[1:]))

    # Pitch (YIN) on the low-passed signal, kept on speech frames only.
    centres = np.arange(n) * hop + length // 2
    f0, voicing = np.full(n, np.nan), np.zeros(n)
    if is_speech.any():  # pitch is only wanted where there is speech
        f0[is_speech], voicing[is_speech] = _yin(_lowpass(y, rate, LOWPASS_HZ), rate, centres[is_speech], length)
    voiced = is_speech & (voicing >= VOICED_P) & (f0 >= F0_MIN * 0.95) & (f0 <= F0_MAX * 1.05)
    for a, b in _runs(voiced):  # 1-2 frame islands (bursts, fricative edges) are not voicing
        if b - a + 1 < MIN_VOICED_FRAMES:
            voiced[a:b + 1] = False
    f0 = np.where(voiced, f0, np.nan)

    boundaries = tuple(_contour(e, "pause" if k < len(speech) - 1 else "end", times, energy, is_speech, f0,
                                voicing, voiced) for k, (_, e) in enumerate(speech))
    if is_speech.any():
        snr = float(np.median(energy[is_speech]) - np.median(floor[is_speech]))
        voiced_share = float(voiced[is_speech].mean())
        snr_factor = float(np.clip((snr - SNR_FLOOR_DB) / (SNR_FULL_DB - SNR_FLOOR_DB), 0.0, 1.0))
        kappa = float(voicing[is_speech].mean()) * snr_factor
    else:
        snr, voiced_share, kappa = 0.0, 0.0, 0.0
    median = float(np.nanmedian(f0)) if voiced.any() else float("nan")
    return Hearing(rate, x.size / rate, times, energy, floor, is_speech, f0, voicing, speech, pauses,
                   boundaries, median, voiced_share, snr, kappa)


# --- evaluation ---------------------------------------------------------------------------------

# Answer units: sentence-final ones (espeak-ng's declarative tune falls at a '.') and unfinished
# phrases (a ',' gets its continuation tune). Even-indexed texts serve the TRAIN set, odd-indexed
# ones the HELD-OUT set, so held-out answers are new words as well as new voices.
FINAL_UNITS = (
    "I have not been sleeping well.", "Most days I feel tired.", "It has been like this for a month.",
    "I still see my friends.", "Work has been hard lately.", "I do not enjoy cooking any more.",
    "My appetite is about the same.", "I try to keep busy.", "Some weeks are better than others.",
    "I think about it every night.", "Nothing really helps.", "I feel fine most of the time.",
    "My sister calls me on Sundays.", "I stopped going to the gym.", "It is hard to concentrate.",
    "I get headaches in the afternoon.")
UNFINISHED_UNITS = (
    "Most nights I lie awake,", "When I get home from work,", "If I am honest with you,",
    "Over the last two weeks,", "Even on a good day,", "Since my father passed away,",
    "After the accident last year,", "Before I go to bed,", "Whenever I think about it,",
    "On most mornings,", "When the phone rings,", "Now and then,", "At the weekend,",
    "Once in a while,", "In the middle of the night,", "When my children visit,")
# Voices from `espeak-ng --voices=en` with variants from `espeak-ng --voices=variant`.
VOICE_SETS = {
    "train": {"voices": ("en+f2", "en+m3", "en-us+f1", "en-gb-x-rp+m2"), "rates": (150, 175),
              "pitches": (40, 50, 60)},
    "heldout": {"voices": ("en+f4", "en+m7", "en-us+f3", "en-gb-scotland+m5", "en-029+m4"),
                "rates": (130, 200), "pitches": (30, 70)},
}
PAUSE_RANGE_S = (0.25, 1.2)  # interview pauses between units (assumption)
LEAD_S, TAIL_S = 0.3, 0.6    # silence before the answer and after it (the robot waits)
NOISE_SNR_DB = 20.0


def draw_answer(rng: np.random.Generator, split: str = "train", units: int = 3) -> tuple[list[str], list[float], dict]:
    """Units (the last one sentence-final, the others either), pauses and a voice from ``split``."""
    sets = VOICE_SETS[split]
    parity = 0 if split == "train" else 1
    finals, unfinished = FINAL_UNITS[parity::2], UNFINISHED_UNITS[parity::2]
    kinds = [bool(rng.random() < 0.5) for _ in range(units - 1)] + [True]
    texts = [str(finals[rng.integers(len(finals))]) if f else str(unfinished[rng.integers(len(unfinished))])
             for f in kinds]
    pauses = [float(np.round(rng.uniform(*PAUSE_RANGE_S), 3)) for _ in range(units - 1)]
    voice = {"voice": str(sets["voices"][rng.integers(len(sets["voices"]))]),
             "rate_wpm": int(sets["rates"][rng.integers(len(sets["rates"]))]),
             "pitch": int(sets["pitches"][rng.integers(len(sets["pitches"]))])}
    return texts, pauses, voice


def auc(positive: Sequence[float], negative: Sequence[float]) -> float:
    """P(a positive scores above a negative), ties counting half (Mann-Whitney)."""
    p, n = np.asarray(positive, float), np.asarray(negative, float)
    if p.size == 0 or n.size == 0:
        return float("nan")
    return float(((p[:, None] > n[None, :]).sum() + 0.5 * (p[:, None] == n[None, :]).sum()) / (p.size * n.size))


def match_pauses(true: Sequence[tuple[float, float]], found: Sequence[tuple[float, float]]) -> dict[int, int]:
    """Each true pause to the detected pause overlapping it most, each detected one used once."""
    pairs = sorted(((min(t[1], d[1]) - max(t[0], d[0]), i, j) for i, t in enumerate(true)
                    for j, d in enumerate(found) if min(t[1], d[1]) > max(t[0], d[0])), reverse=True)
    out, used = {}, set()
    for _, i, j in pairs:
        if i not in out and j not in used:
            out[i] = j
            used.add(j)
    return out


def score(records: list[tuple[AnswerTruth, Hearing]]) -> dict:
    starts, ends, turn_end, misses, false_alarms, n_true, n_found = [], [], [], 0, 0, 0, 0
    cue_final_mid, cue_comma, cue_end, kappas, voiced = [], [], [], [], []
    for truth, heard in records:
        true, found = truth.pauses, heard.pauses
        match = match_pauses(true, found)
        n_true, n_found = n_true + len(true), n_found + len(found)
        misses += len(true) - len(match)
        false_alarms += len(found) - len(match)
        for i, j in match.items():
            starts.append(1000 * (found[j][0] - true[i][0]))
            ends.append(1000 * (found[j][1] - true[i][1]))
            (cue_final_mid if truth.sentence_final[i] else cue_comma).append(heard.boundaries[j].cue)
        if heard.speech:
            turn_end.append(1000 * (heard.speech[-1][1] - truth.segments[-1][1]))
            cue_end.append(heard.boundaries[-1].cue)
        kappas.append(heard.kappa)
        voiced.append(heard.voiced_share)
    both = np.abs(np.concatenate((starts, ends))) if starts else np.array([np.nan])

    def q(values, p):
        return float(np.quantile(np.abs(values), p)) if len(values) else float("nan")

    def mean(values):
        return float(np.mean(values)) if len(values) else float("nan")

    return {"answers": len(records), "true_pauses": n_true, "detected_pauses": n_found,
            "boundary_err_median_ms": float(np.median(both)), "boundary_err_p90_ms": float(np.quantile(both, 0.9)),
            "pause_start_err_median_ms": q(starts, 0.5), "pause_start_err_p90_ms": q(starts, 0.9),
            "pause_end_err_median_ms": q(ends, 0.5), "pause_end_err_p90_ms": q(ends, 0.9),
            "pause_start_bias_ms": float(np.median(starts)) if starts else float("nan"),
            "turn_end_err_median_ms": q(turn_end, 0.5), "turn_end_err_p90_ms": q(turn_end, 0.9),
            "miss_rate": misses / n_true if n_true else float("nan"),
            "false_alarm_rate": false_alarms / n_found if n_found else 0.0,  # share of detected pauses
            "false_alarms_per_answer": false_alarms / len(records),
            "voiced_share": mean(voiced), "kappa_mean": mean(kappas),
            "cue_mean_end": mean(cue_end), "cue_mean_mid_sentence_final": mean(cue_final_mid),
            "cue_mean_mid_comma": mean(cue_comma),
            "cue_auc_final_vs_comma": auc([*cue_end, *cue_final_mid], cue_comma),
            "cue_auc_end_vs_comma": auc(cue_end, cue_comma)}


def _glide(rng: np.random.Generator, rate: int) -> tuple[np.ndarray, np.ndarray]:
    """A harmonic tone (1/k amplitudes, 8 harmonics) with a linear F0 glide between silences:
    the signal and the true F0 at each sample (0 in the silences)."""
    f_a, f_b = rng.uniform(90, 300), rng.uniform(90, 300)
    on, lead = int(rate * rng.uniform(0.4, 0.9)), int(0.2 * rate)
    f = np.linspace(f_a, f_b, on)
    phase = 2 * np.pi * np.cumsum(f) / rate
    tone = sum(np.sin(k * phase) / k for k in range(1, 9)) * np.hanning(on) ** 0.1
    x = np.concatenate((np.zeros(lead), tone, np.zeros(lead)))
    return x, np.concatenate((np.zeros(lead), f, np.zeros(lead)))


def _f0_synthetic(n: int, rng: np.random.Generator, snr_db: float | None) -> dict:
    """F0 error where the truth is known: harmonic glides (espeak-ng's pitch setting is not an F0
    truth: its tunes move the pitch around a base that each voice scales differently)."""
    errors, rate = [], HEARING_RATE
    for _ in range(n):
        x, f = _glide(rng, rate)
        if snr_db is not None:
            x = add_noise(x, snr_db, rng)
        h = analyse(x, rate)
        centre = np.clip(np.round(h.frame_times * rate).astype(int), 0, f.size - 1)
        ok = np.isfinite(h.f0_hz) & (f[centre] > 0)
        errors.extend(100 * np.abs(h.f0_hz[ok] / f[centre][ok] - 1))
    e = np.asarray(errors) if errors else np.array([np.nan])
    return {"tones": n, "f0_err_median_pct": float(np.median(e)), "f0_err_p90_pct": float(np.quantile(e, 0.9)),
            "f0_gross_error_rate": float(np.mean(e > 20))}


def evaluate(answers: int = 40, seed: int = 0, *, snr_db: float = NOISE_SNR_DB, progress=None) -> dict:
    """Pause boundaries, turn end, voicing, κ and the end-of-turn cue on ``answers`` synthesised
    answers per voice set (TRAIN, HELD-OUT), clean and with white noise at ``snr_db``; and the F0
    error on synthetic harmonic glides. ``progress(str)`` gets a line now and then."""
    if isinstance(answers, bool) or not isinstance(answers, int) or answers < 1:
        raise ValueError(f"answers must be a positive integer, got {answers!r}")
    if espeak_exe() is None:
        raise RuntimeError(_MISSING)
    say = progress or (lambda line: None)
    noise_tag = f"snr{snr_db:g}"
    result = {}
    started = time.perf_counter()
    for s, split in enumerate(VOICE_SETS):
        rng = np.random.default_rng([seed, 0x4EA7, s])
        noise_rng = np.random.default_rng([seed, 0x4015E, s])
        clean, noisy = [], []
        for k in range(answers):
            units, pauses, voice = draw_answer(rng, split)
            x, truth = synthesize_answer(units, pauses, voice, HEARING_RATE, lead_s=LEAD_S, tail_s=TAIL_S)
            clean.append((truth, analyse(x, HEARING_RATE)))
            noisy.append((truth, analyse(add_noise(x, snr_db, noise_rng), HEARING_RATE)))
            if (k + 1) % 10 == 0 or k + 1 == answers:
                say(f"{split}: {k + 1}/{answers} answers ({time.perf_counter() - started:.1f} s)")
        result[split] = score(clean)
        result[f"{split}_{noise_tag}"] = score(noisy)
    tone_rng = np.random.default_rng([seed, 0xF0])
    result["f0_synthetic"] = {"clean": _f0_synthetic(12, tone_rng, None),
                              noise_tag: _f0_synthetic(12, tone_rng, snr_db)}
    result["config"] = {"answers_per_set": answers, "seed": seed, "snr_db": snr_db, "sample_rate": HEARING_RATE,
                        "voice_sets": {k: {kk: list(vv) for kk, vv in v.items()} for k, v in VOICE_SETS.items()},
                        "pause_range_s": list(PAUSE_RANGE_S)}
    return result


def markdown(result: dict) -> str:
    """The evaluation as Markdown tables: one column per voice set and noise condition."""
    names = [k for k in result if k not in ("f0_synthetic", "config")]
    rows = ["| figure | " + " | ".join(n.replace("_", " ") for n in names) + " |", "|---|" + "---|" * len(names)]
    keys = [k for k in result[names[0]] if k not in ("answers",)]
    for key in keys:
        fmt = "{:.0f}" if key.endswith(("_ms", "pauses")) else "{:.3f}"
        rows.append(f"| {key.replace('_', ' ')} | " + " | ".join(fmt.format(result[n][key]) for n in names) + " |")
    out = [f"Answers per set: {result[names[0]]['answers']}", "", *rows]
    if "f0_synthetic" in result:
        f0 = result["f0_synthetic"]
        conds = list(f0)
        out += ["", "F0 on synthetic harmonic glides (known truth):", "",
                "| figure | " + " | ".join(conds) + " |", "|---|" + "---|" * len(conds)]
        for key in f0[conds[0]]:
            out.append(f"| {key.replace('_', ' ')} | " + " | ".join(f"{f0[c][key]:.3g}" for c in conds) + " |")
    return "\n".join(out) + "\n"


def bench_audio(turns: int = 8, seed: int = 0) -> dict:
    """Per-turn cost of synthesising an answer (3 units, 2 pauses, the TRAIN voices) and of
    analysing it, timed separately, and the answer's length."""
    if isinstance(turns, bool) or not isinstance(turns, int) or turns < 1:
        raise ValueError(f"turns must be a positive integer, got {turns!r}")
    if espeak_exe() is None:
        raise RuntimeError(_MISSING)
    rng = np.random.default_rng([seed, 0xBE7C])
    synth_s = analyse_s = audio_s = 0.0
    for _ in range(turns):
        units, pauses, voice = draw_answer(rng, "train")
        start = time.perf_counter()
        x, truth = synthesize_answer(units, pauses, voice, HEARING_RATE)
        mid = time.perf_counter()
        analyse(x, HEARING_RATE)
        synth_s, analyse_s = synth_s + mid - start, analyse_s + time.perf_counter() - mid
        audio_s += truth.duration_s
    return {"turns": turns, "synth_ms_per_turn": round(1000 * synth_s / turns, 1),
            "analyse_ms_per_turn": round(1000 * analyse_s / turns, 1),
            "audio_s_per_turn": round(audio_s / turns, 3)}


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m twin.hearing", description=__doc__.split("\n")[0])
    parser.add_argument("command", choices=("evaluate",))
    parser.add_argument("--answers", type=int, default=40, help="answers per voice set (default 40)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", metavar="PATH", default=None, help="also write the figures as JSON here")
    args = parser.parse_args(argv)
    if args.answers < 1:
        parser.error("--answers must be at least 1")
    if espeak_exe() is None:
        print(f"error: {_MISSING}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    result = evaluate(args.answers, args.seed, progress=lambda line: print(f"[hearing] {line}", file=sys.stderr,
                                                                           flush=True))
    result["config"]["wall_s"] = round(time.perf_counter() - start, 2)
    if args.json:
        atomic_write_json(args.json, result)
    print(markdown(result), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
