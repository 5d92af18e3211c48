"""wear-report: closed-loop interviews per policy, side by side, JSON / Markdown / plot."""

from __future__ import annotations

import json

from control.cli import main


def test_wear_report_compares_two_policies(tmp_path, capsys):
    out = tmp_path / "wear"
    assert main(["wear-report", "--policy", "reference", "--policy", "rule", "--patients", "1", "--out", str(out)]) == 0
    report = json.loads((out / "wear_report.json").read_text())
    assert set(report["policies"]) == {"reference", "rule"}
    row = report["actuators"][0]
    for label in ("reference", "rule"):
        assert row[label]["service_interval_h"] > 0 and 0 <= row[label]["life_used_in_hours"] < 1
        assert (out / label / "wear.json").exists()
    assert (out / "wear_report.png").stat().st_size > 0
    assert "hourly budget share" in (out / "wear_report.md").read_text()
    assert main(["wear-report", "--policy", str(tmp_path / "missing.pt"), "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err
