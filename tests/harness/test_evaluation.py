"""The evaluation harness and the `cogmap eval` command."""

from __future__ import annotations

import csv

import pytest

from cogmap_env.harness.cli import main as cli_main
from cogmap_env.harness.evaluation import COLUMNS, Job, Scenario, markdown_table, run_job, suite


def test_eval_command_writes_csv_and_table(tmp_path, capsys):
    out = tmp_path / "eval"
    cli_main(
        [
            "eval",
            "--policy",
            "random,wall",
            "--suite",
            "quick",
            "--episodes",
            "2",
            "--steps",
            "40",
            "--workers",
            "1",
            "--out",
            str(out),
        ]
    )
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == COLUMNS
    # 2 policies x 2 scenarios x 2 episodes, each with its own seed, the same for both policies
    assert len(rows) == 8
    assert {r["seed"] for r in rows if r["policy"] == "random"} == {
        r["seed"] for r in rows if r["policy"] == "wall"
    }
    assert all(0.0 <= float(r["coverage"]) <= 1.0 and r["steps"] == "40" for r in rows)
    assert all(0 <= int(r["stalled"]) <= 40 for r in rows)  # the episode's longest stall
    table = (out / "results.md").read_text()
    assert table.splitlines()[0].startswith("| policy | robots | episodes | coverage_at_500")
    assert table.splitlines()[0].endswith("| stalled | stalled_over_1000 |")
    assert "| random | 1 | 2 |" in table and "| wall | 2 | 2 |" in table
    assert (out / "coverage.png").stat().st_size > 0
    assert "results.csv" in capsys.readouterr().out


def test_same_job_gives_the_same_row():
    job = Job("random", Scenario("paper_single", 1), episode=0, max_cycles=30)
    a, series_a, _ = run_job(job)
    b, series_b, _ = run_job(job)
    assert series_a == series_b
    assert {k: v for k, v in a.items() if k != "agent_ms_per_step"} == {
        k: v for k, v in b.items() if k != "agent_ms_per_step"
    }


def test_suites_and_table():
    default = suite("default")
    worlds = {s.world for s in default}
    assert {"paper_single", "generated:rooms", "nav2_warehouse"} <= worlds
    assert {s.n_robots for s in default} == {1, 2, 4}
    assert len([s for s in default if s.world == "generated:maze"]) == 30
    with pytest.raises(ValueError, match="unknown suite"):
        suite("everything")
    rows = [{c: 1.0 for c in COLUMNS}, {c: 0.0 for c in COLUMNS}]
    for r in rows:
        r.update(policy="p", n_robots=1)
    rows[1]["steps_to_90"] = None
    assert "| p | 1 | 2 | 0.5 | 0.5 | 0.5 | 0.5 | 0.5 | 0.5 | 1 (1/2) |" in markdown_table(rows)
