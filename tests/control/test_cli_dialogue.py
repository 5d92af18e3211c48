"""The dialogue subcommands: score, interpret, cohort, interview, bench dialogue."""

import json
import subprocess
import sys

import pytest

from control.cli import main


def test_score_json_phq8_and_pclc(capsys):
    assert main(["score", "--instrument", "phq8", "--items", "2,2,1,1,1,1,1,1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["total"] == 10 and out["band"] == "moderate" and out["positive"] is True
    assert main(["score", "--instrument", "pclc", "--items", ",".join(["3"] * 17), "--cutpoint", "50",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["total"] == 51 and out["cluster_b"] == 5 and out["cluster_c"] == 7 and out["cluster_d"] == 5
    assert out["cluster_rule"] is True and out["cutpoint_positive"] is True


@pytest.mark.parametrize("args, message", [
    (["score", "--instrument", "phq8", "--items", "1,2,3"], "expected 8 items, got 3"),
    (["score", "--instrument", "phq8", "--items", "1,2,x,0,0,0,0,0"], "--items must be comma-separated integers"),
    (["score", "--instrument", "phq8", "--items", "0,0,0,0,0,0,0,9"], "item 8 must be in 0..3, got 9"),
    (["score", "--instrument", "gad7", "--items", "0"], "invalid choice: 'gad7'"),
    (["interview", "--patient", "S999", "--out", "x"], "S999"),
    (["cohort", "--out", "x", "--source", "edaic"], "needs the path"),
    (["cohort", "--out", "x", "--source", "daic"], "--source must be synthetic or edaic"),
])
def test_bad_input_one_line_exit_2(args, message, tmp_path):
    result = subprocess.run([sys.executable, "-m", "control.cli", *args], capture_output=True, text=True,
                            cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip() and "GLFW" not in line
             and "warnings.warn" not in line]
    assert len(lines) == 1 and message in lines[0], result.stderr


def test_interpret_json_has_the_documented_keys(capsys):
    assert main(["interpret", "--instrument", "phq8", "nearly every day, honestly", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"level", "confidence", "posterior", "crisis", "tier", "category", "matched", "concepts", "p_risk",
            "evidence"} <= set(out)
    assert out["level"] == 3 and out["crisis"] is False and out["tier"] == "none" and len(out["posterior"]) == 4
    assert main(["interpret", "--instrument", "pclc", "I keep thinking I'd be better off dead", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["crisis"] is False and out["tier"] == "possible" and out["category"] == "passive_ideation"
    assert main(["interpret", "--instrument", "phq8", "Most days. I've got the pills saved up for Friday.",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["crisis"] is True and out["tier"] == "crisis" and out["matched"] and "means" in out["concepts"]


def test_check_risk_prints_the_tier_and_what_decided_it(capsys):
    assert main(["check-risk", "I've been cutting my arms again most nights."]) == 0
    out = capsys.readouterr().out
    assert "crisis: True" in out and "tier: crisis" in out and "category: self_harm" in out
    assert "matched rules:" in out and "concepts:" in out and "classifier: p(risk)" in out
    assert main(["check-risk", "This traffic is killing me.", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["tier"] == "none" and out["crisis"] is False and out["category"] is None


def test_cohort_writes_json(tmp_path, capsys):
    assert main(["cohort", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "cohort.json").read_text())
    assert len(data["patients"]) == 276


def test_interview_writes_transcript_result_and_audit(tmp_path, capsys):
    assert main(["interview", "--patient", "S003", "--seed", "2", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["patient"] == "S003" and len(result["items"]) == 25
    assert {"phq8", "pclc"} == set(result["screening"])
    assert "p_positive" in result["screening"]["phq8"] and "p_cluster_rule" in result["screening"]["pclc"]
    assert (tmp_path / "transcript.md").read_text().startswith("# Interview with patient S003")
    audit = [json.loads(line) for line in (tmp_path / "audit.jsonl").read_text().splitlines()]
    assert all("reason" in entry and "kind" in entry for entry in audit)


def test_bench_dialogue_prints_name_value(capsys):
    assert main(["bench", "dialogue", "--interviews", "3"]) == 0
    values = dict(line.split(": ") for line in capsys.readouterr().out.strip().splitlines())
    assert float(values["text_interviews_per_second"]) > 0
