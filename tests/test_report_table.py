"""The grouped multirun table: mean ± std per group, failed jobs named, references matched."""

from __future__ import annotations

import json
import statistics

from omegaconf import OmegaConf

from enead.report.table import GroupedMetricsTable


def test_grouped_table_averages_each_group_over_its_jobs(tmp_path):
    runs = [("enead", 2.0), ("pdqn", 5.0), ("enead", 4.0), ("pdqn", 7.0), ("enead", 3.0)]
    for job, (agent, ttc) in enumerate(runs):
        (tmp_path / str(job)).mkdir()
        (tmp_path / str(job) / "metrics.json").write_text(
            json.dumps({"agent": agent, "test": {"overall": {"ttc_r": ttc}}})
        )
    (tmp_path / "5").mkdir()  # a job that died before writing metrics.json
    table = GroupedMetricsTable(
        group="agent",
        name="agents",
        columns=[{"header": "TTC-R", "key": "test.overall.ttc_r", "format": ".2f"}],
        reference={"enead": {"ttc_r": 2.13}},
        reference_columns=[{"header": "paper", "key": "ttc_r", "format": ".2f"}],
    )
    table.on_multirun_end(OmegaConf.create({"hydra": {"sweep": {"dir": str(tmp_path)}}}))
    lines = (tmp_path / "agents.md").read_text().splitlines()
    enead = next(line for line in lines if line.startswith("| enead"))
    spread = statistics.stdev([2.0, 4.0, 3.0])
    assert enead == f"| enead | 3 | 3.00 ± {spread:.2f} | 2.13 |"
    assert any(line.startswith("| pdqn | 2 | 6.00 ± 1.41 | - |") for line in lines)
    assert any("jobs 5: failed" in line for line in lines)
    assert (tmp_path / "agents.csv").read_text().splitlines()[0] == "agent,runs,TTC-R,paper"
