"""The E-DAIC loader, on a small release written in the distributed format."""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from dialogue.cohort import AU_NAMES, Cohort
from dialogue.edaic import (
    GAZE_AWAY_RAD,
    EdaicFormatError,
    impute_answers,
    load_edaic,
    sample_items_given_total,
    syllables,
)
from twin.atomic import atomic_write_text

AU_R = ("AU01", "AU02", "AU04", "AU05", "AU06", "AU07", "AU09", "AU10", "AU12", "AU14", "AU15", "AU17",
        "AU20", "AU23", "AU25", "AU26", "AU45")
AU_C = AU_R[:16] + ("AU28", "AU45")
OPENFACE_HEADER = (["frame", "timestamp", "confidence", "success"]
                   + [f"gaze_{e}_{a}" for e in (0, 1) for a in "xyz"] + ["gaze_angle_x", "gaze_angle_y"]
                   + [f"pose_{k}{a}" for k in "TR" for a in "xyz"]
                   + [f"{au}_r" for au in AU_R] + [f"{au}_c" for au in AU_C])
LABEL_HEADER = ["Participant_ID", "Gender", "PHQ_Binary", "PHQ_Score", "PCL-C (PTSD)", "PTSD Severity"]
DETAIL_HEADER = ["Participant_ID", "PHQ_8NoInterest", "PHQ_8Depressed", "PHQ_8Sleep", "PHQ_8Tired",
                 "PHQ_8Appetite", "PHQ_8Failure", "PHQ_8Concentrating", "PHQ_8Moving", "PHQ_8Total"]
SPLITS = {"train": [[300, 1, 1, 12, 0, 40], [301, 0, 0, 5, 0, 30]],
          "dev": [[302, "female", 1, 20, 1, 60]],
          "test": [[303, "male", 0, 0, 0, 17]]}
DETAILED = {300: [2, 2, 1, 2, 1, 2, 1, 1], 302: [3, 3, 3, 3, 2, 2, 2, 2], 303: [0] * 8}  # 301 has no row
FPS = 30.0
# Participant 300's transcript: two answers (gap >= 3 s between them), pauses 0.5 s and 0.8 s.
TRANSCRIPT_300 = [(10.0, 12.0, "i have been feeling okay", 0.93), (12.5, 14.0, "mostly, fine", 0.88),
                  (20.0, 21.0, "yes", 0.95), (21.8, 23.0, "i sleep badly", 0.91)]


def _csv(rows: list[list], sep: str = ",") -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    for row in rows:
        writer.writerow(row)
    text = buffer.getvalue()
    return text.replace(",", sep) if sep != "," else text


def _openface_rows(n_good: int, n_low: int, n_fail: int) -> list[list]:
    """Good frames: AU12 alternates 0.8 / 1.2, every 5th frame looks away, Rx rises 0.01 per frame.
    Low-confidence and failed frames carry extreme values that must not count."""
    rows = []
    for f in range(n_good + n_low + n_fail):
        good = f < n_good
        conf, success = (0.95, 1) if good else ((0.3, 1) if f < n_good + n_low else (0.98, 0))
        au = (0.8 if f % 2 == 0 else 1.2) if good else 5.0
        away = good and f % 5 == 0
        gaze = (0.4, 0.1) if away else ((0.05, -0.02) if good else (1.2, 1.2))
        rx = 0.01 * f if good else 3.0
        row = [f + 1, round(f / FPS, 6), conf, success, 0.1, 0.1, -0.99, 0.1, 0.1, -0.99, *gaze,
               10.0, 20.0, 500.0, rx, 0.0, 0.0]
        row += [au if name in ("AU12", "AU04") else (0.3 if good else 5.0) for name in AU_R]
        row += [1.0 if good else 0.0 for _ in AU_C]
        rows.append(row)
    return rows


def _write_openface(folder: Path, pid: int, rows: list[list], header: list[str] = OPENFACE_HEADER) -> Path:
    path = folder / "features" / f"{pid}_OpenFace2.1.0_Pose_gaze_AUs.csv"
    atomic_write_text(path, _csv([header] + rows, sep=", "))  # OpenFace: ", " and leading-space headers
    return path


def _write_transcript(folder: Path, pid: int, segments: list[tuple]) -> Path:
    path = folder / f"{pid}_Transcript.csv"
    atomic_write_text(path, _csv([["Start_Time", "End_Time", "Text", "Confidence"]] + [list(s) for s in segments]))
    return path


def write_release(root: Path) -> Path:
    for split, rows in SPLITS.items():
        atomic_write_text(root / "labels" / f"{split}_split.csv", _csv([LABEL_HEADER] + rows))
    atomic_write_text(root / "labels" / "Detailed_PHQ8_Labels.csv",
                      _csv([DETAIL_HEADER] + [[pid, *items, sum(items)] for pid, items in DETAILED.items()]))
    data = root / "data"
    _write_openface(data / "300_P", 300, _openface_rows(50, 10, 2))
    _write_transcript(data / "300_P", 300, TRANSCRIPT_300)
    # 301: no data folder at all. 302: only low-confidence frames. 303: a single segment.
    _write_openface(data / "302_P", 302, _openface_rows(0, 20, 0))
    _write_transcript(data / "302_P", 302, [(5.0, 9.0, "not good, not good at all", 0.9),
                                            (9.9, 12.0, "i can't sleep", 0.8)])
    _write_openface(data / "303_P", 303, _openface_rows(30, 0, 0))
    _write_transcript(data / "303_P", 303, [(3.0, 4.0, "fine thanks", 0.97)])
    return root


def _load(root: Path, **kwargs) -> Cohort:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_edaic(root, **kwargs)


@pytest.fixture()
def release(tmp_path: Path) -> Path:
    return write_release(tmp_path / "edaic")


def test_splits_and_labels_are_kept(release):
    cohort = _load(release)
    assert cohort.source == "edaic" and [p.id for p in cohort.patients] == ["300", "301", "302", "303"]
    assert {p.id: p.split for p in cohort.patients} == {"300": "train", "301": "train", "302": "dev", "303": "test"}
    assert [p.id for p in cohort.train()] == ["300", "301"] and [p.id for p in cohort.heldout()] == ["302", "303"]
    assert {p.id: p.gender for p in cohort.patients} == {"300": "male", "301": "female", "302": "female",
                                                        "303": "male"}
    for rows in SPLITS.values():
        for pid, _, binary, score, ptsd, severity in rows:
            p = cohort.get(str(pid))
            assert p.source == "edaic" and p.phq8_total == score and p.pclc_total == severity
            assert p.labels == {"PHQ_Binary": binary, "PHQ_Score": score, "PCL-C (PTSD)": ptsd,
                                "PTSD Severity": severity}
    for pid, items in DETAILED.items():
        assert cohort.get(str(pid)).phq8 == tuple(items)
    assert cohort.get("303").pclc == (1,) * 17  # the lowest total leaves one answer
    assert all(len(p.pclc) == 17 and all(1 <= v <= 5 for v in p.pclc) for p in cohort.patients)
    assert all(0 <= v <= 3 for v in cohort.get("301").phq8)


def test_imputed_is_marked_exactly_where_expected(release):
    cohort = _load(release)
    imputed = {p.id: set(p.imputed) for p in cohort.patients}
    assert {pid for pid, f in imputed.items() if "phq8" in f} == {"301"}
    assert all("pclc" in f and "traits" in f and "profile.onset_latency_s" in f for f in imputed.values())
    face = {"profile.au_mean", "profile.au_sd", "profile.gaze_aversion", "profile.head_motion_energy"}
    assert not face & imputed["300"] and not face & imputed["303"]
    assert face <= imputed["301"] and face <= imputed["302"]  # no file / only low-confidence frames
    speech = {"profile.pause_s", "profile.pause_sd_s", "profile.units_per_answer", "profile.speech_rate_sps"}
    assert not speech & imputed["300"] and not speech & imputed["302"]
    assert speech <= imputed["301"]
    assert {"profile.pause_s", "profile.pause_sd_s"} <= imputed["303"]
    assert "profile.units_per_answer" not in imputed["303"]


def test_low_confidence_and_failed_frames_are_excluded(release):
    p = _load(release).get("300")
    # Only the 50 good frames count: the extreme 5.0 values of the others would move these a lot.
    assert p.profile.au_mean["AU12"] == pytest.approx(1.0)
    assert p.profile.au_sd["AU12"] == pytest.approx(0.2)
    assert p.profile.au_mean["AU01"] == pytest.approx(0.3)
    assert set(p.profile.au_mean) == set(AU_NAMES)
    assert p.profile.gaze_aversion == pytest.approx(10 / 50)  # every 5th good frame beyond 0.25 rad
    assert math.hypot(0.4, 0.1) > GAZE_AWAY_RAD > math.hypot(0.05, -0.02)
    assert p.profile.head_motion_energy == pytest.approx((0.01 * FPS) ** 2)  # 0.3 rad/s in pitch
    lax = _load(release, min_confidence=0.2).get("300")
    assert lax.profile.au_mean["AU12"] > 1.5  # the low-confidence frames do count once allowed


def test_transcript_timing(release):
    cohort = _load(release)
    p = cohort.get("300")
    assert p.profile.pause_s == pytest.approx(0.65) and p.profile.pause_sd_s == pytest.approx(0.15)
    assert p.profile.units_per_answer == pytest.approx(2.0)
    n_syll = sum(syllables(t) for _, _, t, _ in TRANSCRIPT_300)
    assert p.profile.speech_rate_sps == pytest.approx(n_syll / (2.0 + 1.5 + 1.0 + 1.2))
    assert cohort.get("303").profile.units_per_answer == pytest.approx(1.0)
    assert syllables("feeling okay") == 4 and syllables("I sleep badly") == 4


def test_missing_optional_files_warn_naming_the_file(release):
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        load_edaic(release)
    messages = [str(w.message) for w in record if issubclass(w.category, UserWarning)]
    assert any("301_OpenFace2.1.0_Pose_gaze_AUs.csv" in m and "not found" in m for m in messages)
    assert any("301_Transcript.csv" in m for m in messages)
    assert any("302_OpenFace2.1.0_Pose_gaze_AUs.csv" in m and "confidence" in m for m in messages)
    (release / "labels" / "Detailed_PHQ8_Labels.csv").unlink()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cohort = load_edaic(release)
    assert any("Detailed_PHQ8_Labels.csv" in str(w.message) for w in caught)
    assert all("phq8" in p.imputed for p in cohort.patients)
    assert [p.phq8_total for p in cohort.patients] == [12, 5, 20, 0]


def test_seeded_and_round_trips(release):
    a, b, c = _load(release, seed=3), _load(release, seed=3), _load(release, seed=4)
    assert a.to_json() == b.to_json()
    assert a.get("301").phq8 != c.get("301").phq8 or a.get("301").pclc != c.get("301").pclc
    assert Cohort.from_json(json.loads(json.dumps(a.to_json()))) == a


def test_numeric_and_text_gender_and_code_override(release):
    swapped = _load(release, gender_codes={"0": "male", "1": "female"})
    assert swapped.get("300").gender == "female" and swapped.get("303").gender == "male"


def test_conditional_item_sampler_hits_the_total_and_follows_severity():
    rng = np.random.default_rng(0)
    for total in (0, 1, 7, 12, 23, 24):
        items = sample_items_given_total("phq8", total, 0.5, 0.3, rng)
        assert sum(items) == total and all(0 <= v <= 3 for v in items)
    for total in (17, 18, 44, 70, 85):
        items = sample_items_given_total("pclc", total, 0.5, 0.3, rng)
        assert sum(items) == total and all(1 <= v <= 5 for v in items)
    low = np.mean([impute_answers(None, 2, 20, np.random.default_rng(s))[0] for s in range(30)])
    high = np.mean([impute_answers(None, 20, 70, np.random.default_rng(s))[0] for s in range(30)])
    assert high > low + 1.0
    with pytest.raises(ValueError, match="outside"):
        sample_items_given_total("phq8", 25, 0.0, 0.0, rng)


# ---- malformed releases ---------------------------------------------------------------------------

def _rewrite(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    atomic_write_text(path, text.replace(old, new, 1))


def test_missing_column_names_file_and_column(release):
    _rewrite(release / "labels" / "dev_split.csv", "PHQ_Score", "PHQ_Scor")
    with pytest.raises(EdaicFormatError, match=r"dev_split\.csv.*'PHQ_Score'"):
        _load(release)


def test_missing_openface_column_names_file_and_column(release):
    path = release / "data" / "300_P" / "features" / "300_OpenFace2.1.0_Pose_gaze_AUs.csv"
    _rewrite(path, " confidence,", " conf,")
    with pytest.raises(EdaicFormatError, match=r"300_OpenFace2\.1\.0_Pose_gaze_AUs\.csv.*'confidence'"):
        _load(release)


def test_bad_number_names_file_column_and_row(release):
    header = OPENFACE_HEADER
    rows = _openface_rows(10, 0, 0)
    rows[3][header.index("AU12_r")] = "abc"
    _write_openface(release / "data" / "303_P", 303, rows)
    with pytest.raises(EdaicFormatError, match=r"303_OpenFace.*row 5, column 'AU12_r'.*'abc'"):
        _load(release)


def test_bad_label_number_names_file_and_column(release):
    _rewrite(release / "labels" / "test_split.csv", "303,male,0,0,0,17", "303,male,0,zero,0,17")
    with pytest.raises(EdaicFormatError, match=r"test_split\.csv, row 2, column 'PHQ_Score'"):
        _load(release)


def test_item_sum_mismatch_names_participant_and_column(release):
    # The total still agrees with PHQ_Score: only the item sum is wrong.
    _rewrite(release / "labels" / "Detailed_PHQ8_Labels.csv", "300,2,2,1,2,1,2,1,1,12", "300,3,2,1,2,1,2,1,1,12")
    with pytest.raises(EdaicFormatError, match=r"Detailed_PHQ8_Labels\.csv, row 2: participant 300.*sum to 13.*'PHQ_8Total'"):
        _load(release)


def test_detail_total_disagreeing_with_phq_score_is_an_error(release):
    _rewrite(release / "labels" / "train_split.csv", "300,1,1,12,0,40", "300,1,1,11,0,40")
    with pytest.raises(EdaicFormatError, match=r"participant 300.*'PHQ_Score'"):
        _load(release)


def test_unknown_and_duplicate_participants(release):
    details = release / "labels" / "Detailed_PHQ8_Labels.csv"
    atomic_write_text(details, details.read_text() + "999,0,0,0,0,0,0,0,0,0\n")
    with pytest.raises(EdaicFormatError, match=r"Detailed_PHQ8_Labels\.csv, row 5, column 'Participant_ID'.*999"):
        _load(release)
    write_release(release)
    dev = release / "labels" / "dev_split.csv"
    atomic_write_text(dev, dev.read_text() + "300,1,1,12,0,40\n")
    with pytest.raises(EdaicFormatError, match=r"dev_split\.csv, row 3, column 'Participant_ID'.*duplicate"):
        _load(release)


def test_out_of_range_and_bad_transcript(release):
    _rewrite(release / "labels" / "dev_split.csv", "302,female,1,20,1,60", "302,female,1,20,1,90")
    with pytest.raises(EdaicFormatError, match=r"'PTSD Severity'.*90"):
        _load(release)
    write_release(release)
    _write_transcript(release / "data" / "302_P", 302, [(5.0, 4.0, "backwards", 0.9)])
    with pytest.raises(EdaicFormatError, match=r"302_Transcript\.csv, row 2, column 'End_Time'"):
        _load(release)
    write_release(release)
    _rewrite(release / "labels" / "train_split.csv", "301,0,0,5", "301,x,0,5")
    with pytest.raises(EdaicFormatError, match=r"train_split\.csv, row 3, column 'Gender'"):
        _load(release)
