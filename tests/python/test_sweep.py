"""Sweeps from Python (issue 33): Client.sweep_plan, Client.sweep and sweep_report
run the sltune CLI's sweep library against the client's daemon; errors are the
package's exceptions with the library's message; a rerun keeps the points done."""

import json
import os
import re

import pytest

import sltune
from conftest import BUILD

TINY_PLAN = {
    "format": "sltune-sweep-plan", "version": 1, "name": "python-tiny",
    "train_rig": "sim:board", "test_rig": "sim:board", "checkpoint_interval": 2,
    "base": {"num_patterns": 2, "iterations": 4, "jacobian_interval": 1000, "ground_truth_interval": 1000},
    "points": [
        {"id": "end", "factor": "iterations", "value": 4, "spec": {}},
        {"id": "at2", "factor": "iterations", "value": 2, "spec": {}, "checkpoint": 2},
    ],
    "references": [{"id": "gray-ps", "code": "gray-ps"}],
}


@pytest.fixture(autouse=True)
def the_cli_of_this_build(monkeypatch):
    monkeypatch.setenv("SLTUNE_CLI", os.path.join(BUILD, "bin", "sltune"))


def test_the_built_in_plan_at_any_documented_scale(client):
    for scale in (1.0, 0.25, 0.05):
        plan = client.sweep_plan(iterations_scale=scale)
        points = plan["points"] if isinstance(plan, dict) else plan
        assert len(points) > 10 and all("id" in point for point in points)


def test_a_bad_plan_is_invalid_argument_naming_the_file_and_key(client, tmp_path):
    bad = dict(TINY_PLAN, points=[dict(TINY_PLAN["points"][1], checkpoint=3)])
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(sltune.InvalidArgument, match=r"bad.json: points\[0\].checkpoint"):
        client.sweep_plan(str(path))
    path.write_text(json.dumps(dict(TINY_PLAN, references=[{"id": "g", "code": "gray", "k": 12}])))
    with pytest.raises(sltune.InvalidArgument, match=r'bad.json: references\[0\]: unknown field "k"'):
        client.sweep_plan(str(path))
    with pytest.raises(sltune.InvalidArgument, match=r"iterations_scale must be in \(0, 100\], got 0$"):
        client.sweep_plan(iterations_scale=0)


def test_a_sweep_runs_merges_reports_and_resumes(client, tmp_path):
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(TINY_PLAN))
    out = tmp_path / "out"
    results = client.sweep(str(out), str(plan), timeout=600)
    assert sorted(point["id"] for point in results.points) == ["at2", "end"]
    assert results.missing == []
    assert [reference["id"] for reference in results.references] == ["gray-ps"]
    assert results.missing_references == []
    reference = results.references[0]
    assert reference["decoder"] == "own" and reference["cost"]["captures_per_scan"] == reference["num_patterns"] > 0
    assert os.path.exists(results.path)
    sessions_after_first = len(client.sessions())

    again = client.sweep(str(out), str(plan), timeout=600)  # every point is done: nothing runs
    assert sorted(point["id"] for point in again.points) == ["at2", "end"]
    assert len(client.sessions()) == sessions_after_first
    assert again.references == results.references  # not evaluated again: the same result file

    doc = tmp_path / "report" / "report.md"
    written = sltune.sweep_report(results.path, doc=str(doc))
    assert written == str(doc) and doc.read_text().startswith("#")
    page = re.sub(" +", " ", doc.read_text())  # without the tables' padding
    assert "| `gray-ps` | gray-ps | %d | own |" % reference["num_patterns"] in page
    assert any(name.endswith(".png") for name in os.listdir(doc.parent))


def test_without_the_cli_the_sweep_says_what_it_needs(client, monkeypatch):
    monkeypatch.setenv("SLTUNE_CLI", "")
    monkeypatch.setenv("PATH", "/nonexistent")
    with pytest.raises(sltune.FailedPrecondition, match="sltune CLI, which is not on PATH"):
        client.sweep_plan()
