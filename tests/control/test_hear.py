"""A cohort patient's answers voiced with espeak-ng and heard back (``ameca-sim hear``)."""

from __future__ import annotations

import json
import shutil

import pytest

from control.cli import main

needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None,
                                  reason="espeak-ng is not installed: the answers cannot be voiced")


@needs_espeak
def test_a_patients_answers_are_heard_where_they_pause(tmp_path, capsys):
    from control.closed_loop.hearing import hear_patient

    result = hear_patient("S012", answers=3, seed=0)
    f = result["figures"]
    assert f["true_pauses"] >= 3 and f["boundary_err_median_ms"] < 30
    for row in result["answers"]:
        assert len(row["simulated_cues"]) == len(row["heard_cues"]) == len(row["units"])
        assert 0.0 < row["kappa"] <= 1.0
    noisy = hear_patient("S012", answers=3, seed=0, snr_db=10.0)
    assert noisy["figures"]["kappa_mean"] < f["kappa_mean"]  # the channel knows it is worse

    out = tmp_path / "hear.json"
    assert main(["hear", "--answers", "2", "--wav-dir", str(tmp_path / "wav"), "--json", str(out)]) == 0
    assert (tmp_path / "wav" / "answer_02.wav").stat().st_size > 1000
    assert "NaN" not in out.read_text() and json.loads(out.read_text())["patient"] == "S012"
    assert main(["hear", "--answers", "2", "--json", str(out)]) == 2  # never overwritten
    assert "never overwritten" in capsys.readouterr().err


def test_bad_patient_and_noise_are_refused(capsys):
    if shutil.which("espeak-ng") is None:
        assert main(["hear"]) == 2
        assert "espeak-ng is not installed" in capsys.readouterr().err
        return
    assert main(["hear", "--patient", "nobody"]) == 2
    assert "no patient 'nobody'" in capsys.readouterr().err
    assert main(["hear", "--snr-db", "inf"]) == 2
    assert "snr_db" in capsys.readouterr().err
