"""The reproduction report's arithmetic on a hand-made run folder (numbers chosen so that
every ratio is easy to check by hand)."""

from __future__ import annotations

import json

import pytest

from enead.report.end_to_end import summarise, write_report


def metrics(name: str, ene_p: float, ene_d: float, ttc_r: float = 1.0) -> dict:
    values = {
        "ene_p": ene_p,
        "ene_d": ene_d,
        "dr": 100.0 / (ene_p + ene_d),
        "ttc_r": ttc_r,
        "vel": 20.0,
        "ac": 0.5,
        "dec": 0.1,
        "collisions": 0,
        "episodes": 2,
        "ene_q": 0.0,
        "switches_per_km": 0.0,
        "distance_km": 1.0,
    }
    episode = {
        "steps": 100,
        "perception_flops": 1e12,
        "configuration": {"model": "bevfusion", "skip": 0, "interpolation": "linear"},
        "level_timeline": [],
    }
    return {
        "framework": name,
        "label": name,
        "policy": "rpdqn",
        "perception": {"requirement": 0.74},
        "classifier_rate_hz": None,
        "test": {"overall": values, "bands": {"low": values}},
        "episodes": [episode],
    }


def write_run(root, frameworks: dict[str, dict]) -> None:
    for name, data in frameworks.items():
        folder = root / "end_to_end" / name
        folder.mkdir(parents=True)
        (folder / "metrics.json").write_text(json.dumps(data))


def test_ratios_against_auto_and_the_oracle(tmp_path):
    write_run(
        tmp_path,
        {
            "auto": metrics("auto", ene_p=3.0, ene_d=17.0),  # DR 5.0
            "enead": metrics("enead", ene_p=1.0, ene_d=15.0, ttc_r=0.5),  # DR 6.25
            "oracle": metrics("oracle", ene_p=0.8, ene_d=15.0),
        },
    )
    summary = summarise(tmp_path)
    assert list(summary["frameworks"]) == ["auto", "enead", "oracle"]
    assert summary["ene_p_reduction_vs_auto"] == {"low": 3.0, "overall": 3.0}
    assert summary["dr_increase_vs_auto_pct"]["low"] == pytest.approx(25.0)
    # perception alone: 100 / (1 + 17) against 100 / 20
    assert summary["dr_increase_perception_only_pct"]["low"] == pytest.approx(100 * (20 / 18 - 1))
    assert summary["oracle_gap"]["overall"] == pytest.approx(1.25)
    targets = summary["targets"]
    assert targets["ene_p_reduction_vs_auto"]["relation"] == ["within"]
    assert targets["dr_increase_vs_auto_pct"]["relation"] == ["above"]
    assert targets["dr_increase_vs_auto_pct"]["met"] is True
    assert targets["oracle_gap"]["met"] is False  # 1.25 > 1.15
    assert targets["ttc_r_vs_auto"]["met"] is True


def test_the_report_names_missing_stages_and_writes_whole_files(tmp_path):
    write_run(tmp_path, {"auto": metrics("auto", 3.0, 17.0)})
    summary = write_report(tmp_path, {"energy": {"status": "done", "seconds": 3.0}})
    report = (tmp_path / "report.md").read_text()
    assert "The requirements stage has no results in this run." in report
    assert "The classifier stage has no results in this run." in report
    assert summary["targets"] == {}  # no EneAD: no claim measured
    assert json.loads((tmp_path / "summary.json").read_text())["frameworks"]["auto"]
    assert not list(tmp_path.glob(".*tmp*"))  # nothing half-written left behind


def test_the_dictionarys_promise_per_level_beside_what_the_loop_delivered(tmp_path):
    """summary.json's per-level keys and the report's table: the NDS the tuning stage measured
    for each level's answer at EneAD's requirement, and the in-loop NDS per true level."""
    fast = {"tune.model": "sparsebev", "tune.skip": 9, "tune.interpolation": "linear"}
    full = {"tune.model": "bevfusion_e", "tune.skip": 0, "tune.interpolation": "linear"}

    def tuned(level: int, answer: dict) -> dict:
        history = [
            {"job": 0, "status": "ok", "params": fast, "values": {"flops": 1.0, "nds": 0.6}},
            {"job": 1, "status": "ok", "params": full, "values": {"flops": 9.0, "nds": 0.8}},
        ]
        return {
            "overrides": [f"tune.level={level}"],
            "history": history,
            "dictionary": {"0.74": answer},
        }

    results = {
        "objectives": {"flops": "minimize", "nds": "maximize"},
        "instances": [tuned(1, full), tuned(2, full)],
    }
    (tmp_path / "tuning").mkdir()
    (tmp_path / "tuning" / "optimization_results.json").write_text(json.dumps(results))
    enead, oracle = metrics("enead", 1.0, 15.0), metrics("oracle", 0.8, 15.0)
    for job, delivered in ((enead, {"1": 0.79, "2": 0.61}), (oracle, {"1": 0.78, "2": 0.7})):
        job["perception_nds_per_true_level"] = delivered
        job["episodes"] = [{**job["episodes"][0], "level": lv} for lv in (1, 2, 2)]
    write_run(tmp_path, {"enead": enead, "oracle": oracle})
    summary = write_report(tmp_path)
    assert summary["dictionary_at_requirement"]["2"] == {
        "configuration": {"model": "bevfusion_e", "skip": 0, "interpolation": "linear"},
        "accuracy": 0.8,
    }
    assert summary["perception_nds_per_true_level"]["oracle"] == {"1": 0.78, "2": 0.7}
    report = (tmp_path / "report.md").read_text()
    assert "| 2 | 2 | bevfusion_e 0 linear | 0.800 | 0.610 | 0.700 |" in report
