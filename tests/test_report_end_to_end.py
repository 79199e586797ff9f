"""The reproduction report's arithmetic on a hand-made run folder (numbers chosen so that
every ratio is easy to check by hand)."""

from __future__ import annotations

import json

import pytest

from enead.report.end_to_end import write_report
from enead.report.summary import summarise


def metrics(
    name: str, ene_p: float, ene_d: float, ttc_r: float = 1.0, ene_d_steady: float | None = None
) -> dict:
    values = {
        "ene_p": ene_p,
        "ene_d": ene_d,
        "ene_d_steady": ene_d if ene_d_steady is None else ene_d_steady,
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


FAST = {"tune.model": "sparsebev", "tune.skip": 9, "tune.interpolation": "linear"}
FULL = {"tune.model": "bevfusion_e", "tune.skip": 0, "tune.interpolation": "linear"}


def write_tuning(root, instances: list[tuple[int, float, float, dict]]) -> None:
    """tuning/optimization_results.json of a two-configuration sweep: per instance (level,
    NDS of FAST, NDS of FULL, the dictionary's answer at 0.74)."""

    def tuned(level: int, fast_nds: float, full_nds: float, answer: dict) -> dict:
        history = [
            {"job": 0, "status": "ok", "params": FAST, "values": {"flops": 1.0, "nds": fast_nds}},
            {"job": 1, "status": "ok", "params": FULL, "values": {"flops": 9.0, "nds": full_nds}},
        ]
        return {
            "overrides": [f"tune.level={level}"],
            "history": history,
            "dictionary": {"0.74": answer},
        }

    results = {
        "objectives": {"flops": "minimize", "nds": "maximize"},
        "instances": [tuned(*instance) for instance in instances],
    }
    (root / "tuning").mkdir()
    (root / "tuning" / "optimization_results.json").write_text(json.dumps(results))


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
    assert summary["dr_increase_raw_vs_auto_pct"]["low"] == pytest.approx(25.0)
    # perception alone: 100 / (1 + 17) against 100 / 20
    assert summary["dr_increase_perception_only_pct"]["low"] == pytest.approx(100 * (20 / 18 - 1))
    assert summary["oracle_gap"]["overall"] == pytest.approx(1.25)
    targets = summary["targets"]
    assert targets["ene_p_reduction_vs_auto"]["relation"] == ["within"]
    assert targets["dr_increase_vs_auto_pct"]["relation"] == ["above"]
    # one hand-made episode each, without the per-route fields: no interval, so no verdict
    # (the point estimates alone decide nothing; test_report_intervals.py has the verdicts)
    for key in ("dr_increase_vs_auto_pct", "oracle_gap", "ttc_r_vs_auto"):
        assert targets[key]["met"] is None and targets[key]["verdict"] is None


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
    write_tuning(tmp_path, [(1, 0.6, 0.8, FULL), (2, 0.6, 0.8, FULL)])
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


def test_the_report_explains_each_unmet_claim_with_the_runs_own_records(tmp_path):
    """diagnostics (summary.json) and the "Why" bullets, on a run where level 2 meets the
    requirement with no configuration, EneAD's policy is rougher than RP-DQN's and SUMO
    recorded two collisions; every figure checkable by hand."""
    write_tuning(tmp_path, [(1, 0.76, 0.8, FAST), (2, 0.6, 0.7, FULL)])  # 2 falls back
    knobs_fast = {"model": "sparsebev", "skip": 9, "interpolation": "linear"}
    knobs_full = {"model": "bevfusion_e", "skip": 0, "interpolation": "linear"}
    auto = metrics("auto", ene_p=1.5, ene_d=17.0)  # Ene-P reduction 1.5x: below the paper's
    auto["episodes"][0]["perception_flops"] = 3e12
    enead = metrics("enead", ene_p=1.0, ene_d=15.0)  # DR +15.6 %: above the paper's
    enead["policy"] = "enead"
    for band_values in (enead["test"]["overall"], enead["test"]["bands"]["low"]):
        band_values.update(ac=0.6, collisions=2)
    rear_end = {"type": "collision", "bumper_gap_m": 2.4, "ego_changing_lane": False}
    side = {"type": "side", "bumper_gap_m": None, "ego_changing_lane": True}
    enead["episodes"] = [
        {  # 10 s: level 1 for 2.5 s, then level 2
            "steps": 100,
            "band": "low",
            "perception_flops": 1e12,
            "level_timeline": [[3.0, 1, knobs_fast], [5.5, 2, knobs_full]],
            "collision": rear_end,
        },
        {  # 10 s at level 2
            "steps": 100,
            "band": "medium",
            "perception_flops": 1e12,
            "level_timeline": [[0.0, 2, knobs_full]],
            "collision": side,
        },
    ]
    write_run(tmp_path, {"auto": auto, "enead": enead})
    for agent, ac, collisions, truth in (("enead", 0.7, 3, 1), ("rpdqn", 0.4, 4, 2)):
        folder = tmp_path / "decision" / agent
        folder.mkdir(parents=True)
        test = {"ttc_r": 1.0, "vel": 20.0, "ac": ac, "dec": 0.1, "collisions": collisions}
        data = {
            "test": {"overall": test},
            "test_ground_truth": {"overall": {"collisions": truth}},
            "test_shielded": {"overall": {"collisions": 0}} if agent == "enead" else None,
            "training": {"frames": 1000, "seconds": 10.0},
        }
        (folder / "metrics.json").write_text(json.dumps(data))

    summary = write_report(tmp_path)
    d = summary["diagnostics"]
    assert d["ene_p"]["levels_meeting_requirement"] == ["1"]
    assert d["ene_p"]["levels_below_requirement"] == ["2"]
    assert d["ene_p"]["time_share_at_levels_below_requirement"] == {
        "low": pytest.approx(0.75),
        "medium": pytest.approx(1.0),
        "overall": pytest.approx(17.5 / 20),
    }
    # 402 frames (two per step and the reset frame of each episode) for 2e12 FLOPs
    assert d["ene_p"]["gflops_per_frame"]["enead"] == pytest.approx(2e12 / 402 / 1e9)
    assert d["ene_p"]["gflops_per_frame"]["auto"] == pytest.approx(3e12 / 201 / 1e9)
    assert d["policies"]["enead"] == {
        "agent": "enead",
        "ttc_r": 1.0,
        "vel": 20.0,
        "ac": 0.7,
        "dec": 0.1,
        "collisions": 3,
        "collisions_ground_truth": 1,
        "collisions_shielded": 0,
    }
    assert d["policies"]["auto"]["agent"] == "rpdqn"
    assert d["policies"]["auto"]["collisions_shielded"] is None  # not driven under it
    assert d["collisions"]["enead"] == {
        "recorded": 2,
        "by_type": {"collision": 1, "side": 1},
        "rear_end_before_contact": 1,
        "during_lane_change": 1,
    }
    assert d["collisions"]["auto"]["recorded"] == 0
    report = (tmp_path / "report.md").read_text()
    why = report.split("### Why, measured in this run", 1)[1]
    assert "meets it on level(s) 2" in why
    assert "level 2: bevfusion_e 0 linear, NDS 0.700" in why
    assert "88 % of its driving time (per band: low 75 %, medium 100 %)" in why
    assert "**DR.**" in why
    assert "AC 0.70 against 0.40, the same ordering as in the loop" in why
    assert (
        "enead 2 (1 rear-end, 1 side; 1 of them registered before contact, 1 during the "
        "ego's lane change); auto 0"
    ) in why
    assert "3 times with perception, 1 on ground truth, 0 under the safety shield" in why
    assert "DEC" not in why.split("**Collisions**")[0]  # DEC is met: no bullet names it


def test_no_why_section_when_every_claim_holds(tmp_path):
    write_run(
        tmp_path,
        {
            "auto": metrics("auto", ene_p=3.0, ene_d=15.0),
            "enead": metrics("enead", ene_p=1.0, ene_d=16.0),  # 3x; DR +5.9 %: in range
        },
    )
    summary = write_report(tmp_path)
    assert summary["targets"]["ene_p_reduction_vs_auto"]["relation"] == ["within"]
    assert summary["targets"]["no_collisions"]["verdict"] == "met"  # a count: no interval
    assert "### Why" not in (tmp_path / "report.md").read_text()


def test_the_band_figure_has_a_visible_panel_for_every_metric(tmp_path):
    """Every column of the end-to-end table but the episode count gets its own panel (a
    fixed 2 x 4 grid once dropped the in-loop NDS and blanked DEC's panel)."""
    from enead.report.figures import bar_charts
    from enead.report.summary import COLUMNS

    frameworks = {"auto": {"low": {k: 1.0 for k, _, _ in COLUMNS}}}
    titles = bar_charts(tmp_path / "bands.png", frameworks)
    assert titles == [header for key, header, _ in COLUMNS if key != "episodes"]
    assert (tmp_path / "bands.png").stat().st_size > 10_000


def test_the_levels_section_shows_each_level_with_its_interval_and_tuned_requirements(tmp_path):
    import json

    from enead.report.stage_sections import levels_section

    (tmp_path / "scenarios").mkdir()
    levels = {
        "labeller": "sparsebev", "draws": 8, "group_by": ["condition", "severity"],
        "cut": "gaps", "retest_agreement": 0.96,
        "per_level": [
            {"level": 1, "kinds": ["clear/0", "rain/1"], "scenarios": 30, "nds_mean": 0.55,
             "nds_ci95": [0.54, 0.56]},
            {"level": 2, "kinds": ["fog/3"], "scenarios": 10, "nds_mean": 0.3, "nds_ci95": None},
        ],
    }  # fmt: skip
    (tmp_path / "scenarios" / "metrics.json").write_text(json.dumps({"levels": levels}))
    lines: list[str] = []
    levels_section(lines, tmp_path)
    text = "\n".join(lines)
    assert "0.960 of the scenarios keep their level" in text
    assert "| 1 | clear/0, rain/1 | 30 | 0.550 [0.540, 0.560] | - |" in text
    assert "| 2 | fog/3 | 10 | 0.300 [-, -] | - |" in text  # no tuning stage: no count
    assert summarise(tmp_path)["levels"] == levels


def test_the_report_command_refuses_a_folder_without_stages(tmp_path, capsys):
    from enead.report.__main__ import main

    with pytest.raises(SystemExit) as refused:
        main([str(tmp_path)])
    assert refused.value.code == 2  # bad input (docs/cli.md)
    assert "holds no stage of a reproduction" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # nothing written
    with pytest.raises(SystemExit) as refused:
        main([str(tmp_path / "missing")])
    assert refused.value.code == 2
    assert "is not a folder" in capsys.readouterr().err


def test_an_episodes_time_and_frames_come_from_its_own_record():
    """The report restated the env's 0.1 s decision period and two frames a step; a run at
    another period (decision.env.decision_period_s) read its time and FLOPs per frame wrong."""
    from enead.report.summary import configuration_time, gflops_per_frame

    knobs = {"model": "sparsebev", "skip": 1, "interpolation": "linear"}
    slow = {"steps": 100, "configuration": knobs, "level_timeline": [], "perception_flops": 8.04e11}
    slow.update(step_s=0.2, frames_per_step=4)
    assert configuration_time(slow) == {"sparsebev skip 1 linear": pytest.approx(20.0)}
    assert gflops_per_frame([slow]) == pytest.approx(804.0 / 401)  # 100 x 4 frames + the reset's
    legacy = {k: v for k, v in slow.items() if k not in ("step_s", "frames_per_step")}
    assert configuration_time(legacy) == {"sparsebev skip 1 linear": pytest.approx(10.0)}
    assert gflops_per_frame([legacy]) == pytest.approx(804.0 / 201)


def test_the_dr_claims_figure_is_its_intervals_estimate_on_the_steady_ene_d(tmp_path):
    """The DR claim is judged on the steady Ene-D (its interval, enead.report.claims); the
    figure reported beside the interval must be that same comparison, with the raw Ene-D's
    shown apart (it was the raw one: +25.1 % printed beside an interval around +21.3 %)."""
    write_run(
        tmp_path,
        {
            # raw: DR 5.0 vs 6.25 (+25 %); steady: 100 / 19 vs 100 / 14 (+35.7 %)
            "auto": metrics("auto", ene_p=3.0, ene_d=17.0, ene_d_steady=16.0),
            "enead": metrics("enead", ene_p=1.0, ene_d=15.0, ene_d_steady=13.0),
            "oracle": metrics("oracle", ene_p=0.8, ene_d=15.0),
        },
    )
    summary = summarise(tmp_path)
    assert summary["dr_increase_vs_auto_pct"]["low"] == pytest.approx(100 * (19 / 14 - 1))
    assert summary["dr_increase_raw_vs_auto_pct"]["low"] == pytest.approx(25.0)
    # perception alone, on the steady Ene-D held at Auto's: 100 / (1 + 16) against 100 / 19
    assert summary["dr_increase_perception_only_pct"]["low"] == pytest.approx(100 * (19 / 17 - 1))


def test_the_recorded_runs_dr_figures_equal_their_intervals_estimates():
    """On the recorded run's own episodes (docs/results/reproduce_default): each band's DR
    increase in summary.json is the estimate of the interval it is judged by."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "docs/results/reproduce_default/summary.json"
    summary = json.loads(path.read_text())
    bands = summary["targets"]["dr_increase_vs_auto_pct"]["interval"]["bands"]
    for band, interval in bands.items():
        assert interval["metric"] == "dr_steady"
        assert summary["dr_increase_vs_auto_pct"][band] == pytest.approx(interval["estimate"])
