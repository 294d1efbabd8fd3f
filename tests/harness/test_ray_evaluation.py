"""`cogmap eval --backend ray` on a local Ray instance: the same rows as local workers."""

from __future__ import annotations

import pytest

pytest.importorskip("ray")

from cogmap_env.harness import cli  # noqa: E402
from cogmap_env.harness.evaluation import run_evaluation, world_scenarios  # noqa: E402

#: Wall-clock columns, which differ between any two runs.
TIMING = {"agent_ms_per_step"}


@pytest.mark.slow
def test_ray_backend_gives_the_local_rows(tmp_path):
    scenarios = world_scenarios(["paper_two_robots", "generated:rooms#2"], [1, 2])
    kwargs = dict(episodes=2, max_cycles=80, progress=False, scenarios=scenarios)
    local = run_evaluation(["random", "wall"], workers=1, out_dir=tmp_path / "local", **kwargs)
    ray_rows = run_evaluation(
        ["random", "wall"], workers=2, out_dir=tmp_path / "ray", backend="ray", **kwargs
    )
    assert len(local.rows) == len(ray_rows.rows) == 16
    for a, b in zip(local.rows, ray_rows.rows):
        assert {k: v for k, v in a.items() if k not in TIMING} == {
            k: v for k, v in b.items() if k not in TIMING
        }
    assert (tmp_path / "ray" / "results.csv").read_text().count("\n") == 17


def test_address_without_ray_backend_is_refused(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["eval", "--policy", "random", "--world", "paper_two_robots", "--address", "x"])
    assert exit_info.value.code == 2
    assert "--address goes with --backend ray" in capsys.readouterr().err
