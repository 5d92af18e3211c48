"""wear-report: closed-loop interviews per policy, side by side, JSON / Markdown / plot."""

from __future__ import annotations

import json

import pytest

from control.cli import main


def _strict(text: str):
    return json.loads(text, parse_constant=lambda x: pytest.fail(f"non-finite {x} in the JSON"))


def test_wear_report_compares_two_policies(tmp_path, capsys, monkeypatch):
    import twin.specs
    from twin.paths import models_dir

    # The jaw's plan cut to 1000 reversals an hour: speech puts jaw_pitch over budget under both policies.
    side = json.loads((models_dir() / "ameca" / "actuators.json").read_text())
    side["families"]["jaw"]["budget"]["reversals_per_h"] = 1000
    lean = tmp_path / "actuators.json"
    lean.write_text(json.dumps(side))
    monkeypatch.setattr(twin.specs, "default_specs_path", lambda: lean)
    out = tmp_path / "wear"
    assert main(["wear-report", "--policy", "reference", "--policy", "rule", "--patients", "1", "--out", str(out)]) == 0
    report = _strict((out / "wear_report.json").read_text())
    assert set(report["policies"]) == {"reference", "rule"}
    rows = {row["actuator"]: row for row in report["actuators"]}
    for label in ("reference", "rule"):
        for row in rows.values():
            assert row[label]["service_interval_h"] > 0 and 0 <= row[label]["life_used_in_hours"] < 1
        assert (out / label / "wear.json").exists()
        jaw = rows["jaw_pitch"][label]
        assert jaw["over_budget"] and jaw["worst_resource"] == "reversals" and jaw["budget_plan"] == "jaw"
        assert jaw["worst_budget_share_per_hour"] == pytest.approx(jaw["per_hour"]["reversals"] / 1000)
        assert report["total"][label]["worst_actuator"] == "jaw_pitch"
        assert report["total"][label]["over_budget"] == ["jaw_pitch"]
        assert not any(row[label]["over_budget"] for name, row in rows.items() if name != "jaw_pitch")
    # The table's first row is the actuator furthest over its budget.
    assert report["actuators"][0]["actuator"] == "jaw_pitch"
    assert (out / "wear_report.png").stat().st_size > 0
    md = (out / "wear_report.md").read_text()
    assert "hourly budget share" in md and "use per hour / budget per hour" in md and "1.0 = on budget" in md
    lines = md.splitlines()
    jaw_line = next(line for line in lines if line.startswith("| jaw_pitch |"))
    assert "⚠ reference, rule" in jaw_line and jaw_line.count("**") == 4  # bold in both policies' cells
    other = next(line for line in lines if line.startswith("| ") and "_" in line.split("|")[1]
                 and not line.startswith("| jaw_pitch |"))
    assert "| — |" in other and "**" not in other
    assert main(["wear-report", "--policy", str(tmp_path / "missing.pt"), "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_default_budgets_hold_a_normal_interview(tmp_path):
    """Per-family plans: the mouth's speech is within its plan (the single default put jaw and lip
    counts over budget under every policy), so nothing is over budget under the reference policy."""
    from control.closed_loop.wear_report import policy_wear

    summary = policy_wear("reference", patients=1)
    total = summary["total"]
    assert total["over_budget"] == [] and 0.3 < total["worst_budget_share"] < 1.0
    plans = {a["budget"]["plan"] for a in summary["actuators"].values()}
    assert plans == {"neck", "eye", "lid", "brow", "jaw", "lip", "nose"}
