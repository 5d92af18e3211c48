"""Load the E-DAIC release (AVEC 2019) that a licensed user holds into a ``Cohort``.

Layout read (as distributed): ``labels/{train,dev,test}_split.csv``, ``labels/Detailed_PHQ8_Labels.csv``,
``data/<id>_P/<id>_Transcript.csv`` and ``data/<id>_P/features/<id>_OpenFace2.1.0_Pose_gaze_AUs.csv``.

What is measured and what is imputed (listed per patient in ``Patient.imputed``):
* PHQ-8 items from Detailed_PHQ8_Labels when the participant has a row, else sampled from the cohort
  model given PHQ_Score ("phq8"). PCL-C items are always sampled given PTSD Severity ("pclc").
* Latent d and p are draws from their posterior under the cohort model given those answers.
* AU means / SDs, gaze aversion and head-motion energy from OpenFace (frames with success == 1 and
  confidence >= min_confidence only); pauses, speech units per answer and speech rate from the
  transcript. E-DAIC transcripts hold only the participant's speech, so the onset latency after a
  question cannot be measured: it comes from the model, as do shoulder posture, pitch (eGeMAPS is not
  read) and the traits. Each model-filled profile field is listed as "profile.<field>".
* Randomness: one generator per participant from (seed, participant id), so a patient's draws do not
  depend on which other participants the release holds.
Missing optional files (Detailed_PHQ8_Labels, a transcript, an OpenFace file) fall back to the model
with a ``warnings.warn`` naming the file; malformed files raise ``EdaicFormatError``.
"""

from __future__ import annotations

import csv
import math
import os
import re
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from dialogue.cohort import (
    AU_NAMES,
    EFFECTS,
    Cohort,
    NonverbalProfile,
    Patient,
    category_probabilities,
    crisis_eligible,
    derive_traits,
    generate_cohort,
    model_profile,
    reaction_law,
    sum_distribution,
)
from dialogue.instruments import PCLC, PHQ8

REACTION_STREAM = 0x5EAC  # the response law's own stream beside a participant's, so other draws stay as they were

SPLIT_FILES = {"train": "train_split.csv", "dev": "dev_split.csv", "test": "test_split.csv"}
LABEL_COLUMNS = ("Participant_ID", "Gender", "PHQ_Binary", "PHQ_Score", "PCL-C (PTSD)", "PTSD Severity")
DETAIL_FILE = "Detailed_PHQ8_Labels.csv"
DETAIL_COLUMNS = ("Participant_ID",) + tuple(item.key for item in PHQ8.items) + ("PHQ_8Total",)
OPENFACE_COLUMNS = ("frame", "timestamp", "confidence", "success", "gaze_angle_x", "gaze_angle_y",
                    "pose_Rx", "pose_Ry", "pose_Rz") + tuple(f"{au}_r" for au in AU_NAMES)
TRANSCRIPT_COLUMNS = ("Start_Time", "End_Time", "Text", "Confidence")
# Numeric Gender codes: 0 = female, 1 = male is the coding reported for DAIC-WOZ / E-DAIC label files
# (not verified against the release here); pass gender_codes to override.
DEFAULT_GENDER_CODES = {"0": "female", "1": "male"}
_GENDER_WORDS = {"female": "female", "f": "female", "woman": "female", "male": "male", "m": "male",
                 "man": "male", "": "unknown", "unknown": "unknown"}
# Looking away: |(gaze_angle_x, gaze_angle_y)| beyond 0.25 rad (~14 deg) from the camera axis, i.e.
# clearly off the interviewer's face on the screen next to the camera (assumption).
GAZE_AWAY_RAD = 0.25
# Gaps between the participant's segments shorter than 3 s are pauses within one answer; longer gaps
# hold the interviewer's next question (spoken-dialogue systems give up after ~3 s; assumption).
PAUSE_MAX_S = 3.0
_GRID = np.linspace(-5.0, 5.0, 801)  # latent grid for posterior draws (step 0.0125)
# Model fields that E-DAIC never measures here.
_ALWAYS_MODEL = ("profile.shoulder_posture", "profile.pitch_hz", "profile.pitch_variability_st",
                 "profile.onset_latency_s", "profile.onset_latency_sd_s")


class EdaicFormatError(ValueError):
    """A release file that does not have the documented E-DAIC format."""


def _read_csv(path: Path, required: tuple[str, ...]) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header (stripped) and (line number, stripped cells) rows; every required column must exist."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            rows = list(csv.reader(handle, skipinitialspace=True))
    except FileNotFoundError:
        raise EdaicFormatError(f"{path}: file not found") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise EdaicFormatError(f"{path}: not a readable CSV file ({exc})") from None
    if not rows:
        raise EdaicFormatError(f"{path}: empty file, expected columns {', '.join(required)}")
    header = [h.strip() for h in rows[0]]
    for column in required:
        if column not in header:
            raise EdaicFormatError(f"{path}: missing column {column!r} (header: {', '.join(header)})")
    body = []
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise EdaicFormatError(f"{path}, row {line}: {len(row)} cells, the header has {len(header)}")
        body.append((line, [cell.strip() for cell in row]))
    return header, body


def _number(path: Path, line: int, column: str, text: str, integer: bool = False,
            lo: float | None = None, hi: float | None = None) -> float:
    try:
        value = float(text)
    except ValueError:
        raise EdaicFormatError(f"{path}, row {line}, column {column!r}: not a number: {text!r}") from None
    if not math.isfinite(value) or (integer and not value.is_integer()):
        raise EdaicFormatError(f"{path}, row {line}, column {column!r}: expected "
                               f"{'an integer' if integer else 'a finite number'}, got {text!r}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise EdaicFormatError(f"{path}, row {line}, column {column!r}: {text} outside {lo}..{hi}")
    return value


def _column(path: Path, rows: list[tuple[int, list[str]]], column: str, index: int) -> np.ndarray:
    """One numeric column; fast path through numpy, cell-by-cell only to name a bad row."""
    try:
        values = np.array([row[index] for _, row in rows], dtype=float)
        if np.isfinite(values).all():
            return values
    except ValueError:
        pass
    return np.array([_number(path, line, column, row[index]) for line, row in rows])


@dataclass(frozen=True)
class _Labels:
    split: str
    gender: str
    phq_score: int
    ptsd_severity: int
    labels: dict[str, float]


def _gender(path: Path, line: int, text: str, codes: dict[str, str]) -> str:
    key = text.strip().lower()
    if re.fullmatch(r"\d+(\.0*)?", key):  # "1" and "1.0" are the same code
        key = str(int(float(key)))
    if key in codes:
        return codes[key]
    if key in _GENDER_WORDS:
        return _GENDER_WORDS[key]
    raise EdaicFormatError(f"{path}, row {line}, column 'Gender': unknown value {text!r} "
                           f"(numeric codes {codes}, or female / male)")


def read_labels(root: Path, gender_codes: dict[str, str]) -> dict[str, _Labels]:
    """Participant id -> split and labels, from the three split files."""
    found: dict[str, _Labels] = {}
    for split, name in SPLIT_FILES.items():
        path = root / "labels" / name
        header, rows = _read_csv(path, LABEL_COLUMNS)
        col = {c: header.index(c) for c in LABEL_COLUMNS}
        for line, row in rows:
            pid = str(int(_number(path, line, "Participant_ID", row[col["Participant_ID"]], integer=True)))
            if pid in found:
                raise EdaicFormatError(f"{path}, row {line}, column 'Participant_ID': duplicate participant "
                                       f"{pid} (already in the {found[pid].split} split)")
            num = {c: int(_number(path, line, c, row[col[c]], True, lo, hi)) for c, lo, hi in (
                ("PHQ_Binary", 0, 1), ("PHQ_Score", 0, 24), ("PCL-C (PTSD)", 0, 1), ("PTSD Severity", 17, 85))}
            if num["PHQ_Binary"] != int(num["PHQ_Score"] >= 10):
                warnings.warn(f"{path}, row {line}: participant {pid} has PHQ_Binary {num['PHQ_Binary']} but "
                              f"PHQ_Score {num['PHQ_Score']}; the score is used", stacklevel=3)
            found[pid] = _Labels(split, _gender(path, line, row[col["Gender"]], gender_codes),
                                 num["PHQ_Score"], num["PTSD Severity"], {k: float(v) for k, v in num.items()})
    return found


def read_detailed_phq8(root: Path, labels: dict[str, _Labels]) -> dict[str, tuple[int, ...]]:
    """Participant id -> the 8 PHQ-8 answers, checked against PHQ_8Total and PHQ_Score."""
    path = root / "labels" / DETAIL_FILE
    if not path.exists():
        warnings.warn(f"{path}: not found; every participant's PHQ-8 items are imputed from PHQ_Score",
                      stacklevel=3)
        return {}
    header, rows = _read_csv(path, DETAIL_COLUMNS)
    col = {c: header.index(c) for c in DETAIL_COLUMNS}
    items: dict[str, tuple[int, ...]] = {}
    for line, row in rows:
        pid = str(int(_number(path, line, "Participant_ID", row[col["Participant_ID"]], integer=True)))
        if pid not in labels:
            raise EdaicFormatError(f"{path}, row {line}, column 'Participant_ID': participant {pid} is in no "
                                   f"split file")
        if pid in items:
            raise EdaicFormatError(f"{path}, row {line}, column 'Participant_ID': duplicate participant {pid}")
        answers = tuple(int(_number(path, line, item.key, row[col[item.key]], True, 0, 3)) for item in PHQ8.items)
        total = int(_number(path, line, "PHQ_8Total", row[col["PHQ_8Total"]], True, 0, 24))
        if sum(answers) != total:
            raise EdaicFormatError(f"{path}, row {line}: participant {pid}'s items PHQ_8NoInterest..PHQ_8Moving "
                                   f"sum to {sum(answers)}, column 'PHQ_8Total' says {total}")
        if total != labels[pid].phq_score:
            raise EdaicFormatError(f"{path}, row {line}: participant {pid}'s column 'PHQ_8Total' is {total}, "
                                   f"column 'PHQ_Score' of {SPLIT_FILES[labels[pid].split]} is "
                                   f"{labels[pid].phq_score}")
        items[pid] = answers
    return items


@dataclass(frozen=True)
class FaceSummary:
    au_mean: dict[str, float]
    au_sd: dict[str, float]
    gaze_aversion: float
    head_motion_energy: float | None  # None without two consecutive valid frames
    frames_used: int
    frames_total: int


def read_openface(path: Path, min_confidence: float) -> FaceSummary | None:
    """Summary over frames with success == 1 and confidence >= min_confidence; None if none remain."""
    header, rows = _read_csv(path, OPENFACE_COLUMNS)
    data = np.stack([_column(path, rows, c, header.index(c)) for c in OPENFACE_COLUMNS], axis=1) \
        if rows else np.zeros((0, len(OPENFACE_COLUMNS)))
    frame, stamp, conf, success = data[:, 0], data[:, 1], data[:, 2], data[:, 3]
    valid = (success == 1) & (conf >= min_confidence)
    if not valid.any():
        warnings.warn(f"{path}: no frame with success == 1 and confidence >= {min_confidence}; the face "
                      f"profile comes from the model", stacklevel=3)
        return None
    aus = data[valid, 9:]
    gaze = np.hypot(data[valid, 4], data[valid, 5])
    # Angular velocity from consecutive valid frames (frame numbers one apart): dR / dt.
    pair = valid[:-1] & valid[1:] & (np.diff(frame) == 1) & (np.diff(stamp) > 0)
    energy = None
    if pair.any():
        rate = np.diff(data[:, 6:9], axis=0)[pair] / np.diff(stamp)[pair, None]
        energy = float((rate ** 2).sum(axis=1).mean())
    return FaceSummary({au: float(m) for au, m in zip(AU_NAMES, aus.mean(axis=0))},
                       {au: float(s) for au, s in zip(AU_NAMES, aus.std(axis=0))},
                       float((gaze > GAZE_AWAY_RAD).mean()), energy, int(valid.sum()), len(rows))


@dataclass(frozen=True)
class SpeechSummary:
    pause_s: float | None  # None without any within-answer pause
    pause_sd_s: float | None
    units_per_answer: float
    speech_rate_sps: float | None  # None without speech time


def syllables(text: str) -> int:
    """Vowel-group count per word (a silent final 'e' dropped), at least one per word."""
    count = 0
    for word in re.findall(r"[a-z']+", text.lower()):
        groups = len(re.findall(r"[aeiouy]+", word))
        if groups > 1 and word.endswith("e") and not word.endswith(("le", "ee")):
            groups -= 1
        count += max(1, groups)
    return count


def read_transcript(path: Path) -> SpeechSummary | None:
    """Segments as speech units; gaps < PAUSE_MAX_S are pauses, longer gaps end an answer."""
    header, rows = _read_csv(path, TRANSCRIPT_COLUMNS)
    c = {name: header.index(name) for name in TRANSCRIPT_COLUMNS}
    segments = []
    for line, row in rows:
        start, end = (_number(path, line, k, row[c[k]], lo=0) for k in ("Start_Time", "End_Time"))
        _number(path, line, "Confidence", row[c["Confidence"]])
        if end < start:
            raise EdaicFormatError(f"{path}, row {line}, column 'End_Time': {end} is before Start_Time {start}")
        segments.append((start, end, row[c["Text"]]))
    if not segments:
        warnings.warn(f"{path}: no speech segments; timing comes from the model", stacklevel=3)
        return None
    segments.sort()
    gaps = np.array([b[0] - a[1] for a, b in zip(segments, segments[1:])])
    pauses = gaps[(gaps > 0) & (gaps < PAUSE_MAX_S)]
    answers = 1 + int((gaps >= PAUSE_MAX_S).sum())
    # Segment time includes short pauses inside an ASR segment, so the rate is a slight underestimate.
    speaking = sum(e - s for s, e, _ in segments)
    rate = sum(syllables(t) for _, _, t in segments) / speaking if speaking > 0 else None
    return SpeechSummary(float(pauses.mean()) if pauses.size else None,
                         float(pauses.std()) if pauses.size else None, len(segments) / answers, rate)


def _draw(logp: np.ndarray, rng: np.random.Generator) -> float:
    w = np.exp(logp - logp.max())
    i = int(rng.choice(_GRID.size, p=w / w.sum()))
    return float(_GRID[i] + rng.uniform(-0.5, 0.5) * (_GRID[1] - _GRID[0]))  # spread within the cell


def sample_items_given_total(instrument: str, total: int, depression: float, ptsd: float,
                             rng: np.random.Generator) -> tuple[int, ...]:
    """One item vector with the given total, exactly from the cohort's GRM conditioned on the sum."""
    lowest = PHQ8.min_level if instrument == "phq8" else PCLC.min_level
    probs = category_probabilities(instrument, depression, ptsd)[0]
    n_items, levels = probs.shape
    remaining = int(total) - lowest * n_items
    if not 0 <= remaining <= n_items * (levels - 1):
        raise ValueError(f"{instrument}: total {total} is outside the form's range")
    # tails[i][t] = P(items i.. sum to t): sample front to back given what must remain.
    tails = [sum_distribution(probs[None, i:])[0] for i in range(n_items)] + [np.ones(1)]
    answers = []
    for i in range(n_items):
        tail = tails[i + 1]
        w = np.array([probs[i, k] * tail[remaining - k] if 0 <= remaining - k < tail.size else 0.0
                      for k in range(levels)])
        k = int(rng.choice(levels, p=w / w.sum()))
        answers.append(lowest + k)
        remaining -= k
    return tuple(answers)


def impute_answers(phq_items: tuple[int, ...] | None, phq_score: int, ptsd_severity: int,
                   rng: np.random.Generator) -> tuple[float, float, tuple[int, ...], tuple[int, ...]]:
    """(d, p, PHQ-8 items, PCL-C items): posterior draws of the latents, then items given totals."""
    zeros = np.zeros(_GRID.size)
    probs = category_probabilities("phq8", _GRID, zeros)  # PHQ-8 items depend on d only
    if phq_items is not None:
        loglik = np.log(np.maximum(probs[:, np.arange(8), list(phq_items)], 1e-300)).sum(axis=1)
    else:
        loglik = np.log(np.maximum(sum_distribution(probs)[:, phq_score], 1e-300))
    d = _draw(loglik - 0.5 * _GRID ** 2, rng)
    rho = EFFECTS["comorbidity_rho"].base
    pcl_lik = sum_distribution(category_probabilities("pclc", np.full(_GRID.size, d), _GRID))[:, ptsd_severity - 17]
    prior = -0.5 * (_GRID - rho * d) ** 2 / (1 - rho ** 2)  # p | d
    p = _draw(np.log(np.maximum(pcl_lik, 1e-300)) + prior, rng)
    phq = phq_items if phq_items is not None else sample_items_given_total("phq8", phq_score, d, p, rng)
    return d, p, phq, sample_items_given_total("pclc", ptsd_severity, d, p, rng)


def _profile(pid: str, root: Path, d: float, p: float, gender: str, min_confidence: float,
             rng: np.random.Generator) -> tuple[NonverbalProfile, list[str]]:
    """Model profile with measured fields written over it; returns the model-filled field names."""
    profile = model_profile(d, p, gender, rng)
    filled = list(_ALWAYS_MODEL)
    folder = root / "data" / f"{pid}_P"
    face_path = folder / "features" / f"{pid}_OpenFace2.1.0_Pose_gaze_AUs.csv"
    face = None
    if face_path.exists():
        face = read_openface(face_path, min_confidence)
    else:
        warnings.warn(f"{face_path}: not found; the face profile comes from the model", stacklevel=3)
    if face is None:
        filled += ["profile.au_mean", "profile.au_sd", "profile.gaze_aversion", "profile.head_motion_energy"]
    else:
        profile = replace(profile, au_mean=face.au_mean, au_sd=face.au_sd, gaze_aversion=face.gaze_aversion)
        if face.head_motion_energy is None:
            filled.append("profile.head_motion_energy")
        else:
            profile = replace(profile, head_motion_energy=face.head_motion_energy)
    text_path = folder / f"{pid}_Transcript.csv"
    speech = None
    if text_path.exists():
        speech = read_transcript(text_path)
    else:
        warnings.warn(f"{text_path}: not found; speech timing comes from the model", stacklevel=3)
    if speech is None:
        filled += ["profile.speech_rate_sps", "profile.pause_s", "profile.pause_sd_s", "profile.units_per_answer"]
    else:
        profile = replace(profile, units_per_answer=speech.units_per_answer)
        if speech.speech_rate_sps is None:
            filled.append("profile.speech_rate_sps")
        else:
            profile = replace(profile, speech_rate_sps=speech.speech_rate_sps)
        if speech.pause_s is None:
            filled += ["profile.pause_s", "profile.pause_sd_s"]
        else:
            profile = replace(profile, pause_s=speech.pause_s, pause_sd_s=speech.pause_sd_s)
    return profile, filled


def load_edaic(root: str | os.PathLike[str], seed: int = 0, *, min_confidence: float = 0.8,
               gender_codes: dict[str, str] | None = None) -> Cohort:
    """The release under ``root`` as a Cohort (source "edaic"), keeping the corpus's splits and labels."""
    root = Path(root)
    if not 0.0 <= min_confidence <= 1.0:
        raise ValueError(f"load_edaic: min_confidence must be in 0..1, got {min_confidence}")
    labels = read_labels(root, DEFAULT_GENDER_CODES if gender_codes is None else gender_codes)
    detailed = read_detailed_phq8(root, labels)
    patients = []
    for pid in sorted(labels, key=int):
        lab = labels[pid]
        rng = np.random.default_rng([seed, int(pid)])
        d, p, phq, pcl = impute_answers(detailed.get(pid), lab.phq_score, lab.ptsd_severity, rng)
        profile, filled = _profile(pid, root, d, p, lab.gender, min_confidence, rng)
        imputed = (("phq8",) if pid not in detailed else ()) + ("pclc",) + tuple(filled) + ("traits",)
        crisis = crisis_eligible(phq) and rng.random() < EFFECTS["crisis_rate_among_severe"].base
        traits = derive_traits(profile, d, p, rng)
        traits.update(reaction_law(traits, np.random.default_rng([seed, int(pid), REACTION_STREAM])))
        patients.append(Patient(id=pid, split=lab.split, source="edaic", gender=lab.gender, depression=d,
                                ptsd=p, phq8=phq, pclc=pcl, imputed=imputed, profile=profile,
                                traits=traits, crisis_prone=bool(crisis),
                                labels=dict(lab.labels)))
    return Cohort(tuple(patients), seed, "edaic")


def load_cohort(source: str = "synthetic", path: str | None = None, seed: int = 0):
    """The cohort from ``source``: "synthetic" (``generate_cohort(seed=seed)``) or "edaic" with the
    ``path`` of a licensed E-DAIC release."""
    if source not in ("synthetic", "edaic"):
        raise ValueError(f"--source must be synthetic or edaic PATH, got {source!r}")
    if source == "synthetic":
        return generate_cohort(seed=seed)
    if not path:
        raise ValueError("--source edaic needs the path of the release: --source edaic PATH")
    return load_edaic(path, seed=seed)
