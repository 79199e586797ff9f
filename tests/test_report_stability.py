"""The stable-verdicts check (enead.report.stability): a claim's verdicts across samples,
and the report's at-scale section that asks whether the default run's verdicts hold."""

from __future__ import annotations

import json

import numpy as np
import pytest

from enead.report import stability
from enead.report.end_to_end import write_report
from enead.report.summary import compare_frameworks
from tests.test_report_intervals import framework, route_episodes


@pytest.mark.parametrize(
    "verdicts, expected",
    [
        (["met", "met"], "stable"),
        (["not distinguishable"] * 3, "stable"),
        (["met", "not distinguishable"], "weakened"),
        (["not met", "not distinguishable", "not met"], "weakened"),
        (["met", "not met"], "flipped"),
        (["met", "not distinguishable", "not met"], "flipped"),
        (["met", None], "-"),
    ],
)
def test_agreement(verdicts, expected):
    assert stability.agreement(verdicts) == expected


def write_stage(folder, seed: int, n: int, enead_ene_p: float) -> None:
    rng = np.random.default_rng(seed)
    runs = {
        "auto": route_episodes(rng, n, ene_p=0.9, ene_d=15.0),
        "enead": route_episodes(rng, n, ene_p=enead_ene_p, ene_d=15.0),
        "oracle": route_episodes(rng, n, ene_p=enead_ene_p, ene_d=15.0),
    }
    for name, episodes in runs.items():
        (folder / name).mkdir(parents=True)
        (folder / name / "metrics.json").write_text(json.dumps(framework(name, episodes)))


def test_a_claim_that_holds_on_one_sample_and_fails_on_another_is_flipped(tmp_path, capsys):
    write_stage(tmp_path / "a", 1, 20, enead_ene_p=0.3)  # 3x less than Auto: >= 1.9x, met
    write_stage(tmp_path / "b", 2, 40, enead_ene_p=0.85)  # about 1.06x: not met
    rows = stability.compare(
        {name: compare_frameworks(tmp_path / name)["targets"] for name in ("a", "b")}
    )
    by_claim = {row["claim"]: row for row in rows}
    reduction = by_claim["Ene-P reduction vs Auto (x), low"]
    assert [r["verdict"] for r in reduction["samples"].values()] == ["met", "not met"]
    assert reduction["agreement"] == "flipped"
    assert by_claim["TTC-R, EneAD - Auto (%)"]["agreement"] == "stable"  # the same policy
    out = tmp_path / "stability.md"
    figure, numbers = tmp_path / "stability.png", tmp_path / "samples.json"
    samples = [f"a={tmp_path / 'a'}", f"b={tmp_path / 'b'}"]
    extra = ["--out", str(out), "--figure", str(figure), "--json", str(numbers)]
    assert stability.main(samples + extra) == 0
    assert figure.stat().st_size > 10_000
    written = json.loads(numbers.read_text())
    assert written["b"]["targets"]["ene_p_reduction_vs_auto"]["verdict"] == "not met"
    text = out.read_text()
    assert "| a (20 routes) | b (40 routes) |" in text and "**flipped**" in text
    # what each verdict rests on, per sample: no drive crashed, so the DR premise holds
    assert "cut short: judged on the route pairs where neither" in text
    assert "it is the same | holds | holds |" in text and "| not measured | not measured |" in text
    assert text == capsys.readouterr().out


def test_the_stability_command_names_a_folder_it_cannot_read(tmp_path, capsys):
    write_stage(tmp_path / "a", 1, 5, enead_ene_p=0.3)
    with pytest.raises(SystemExit):
        stability.main([f"a={tmp_path / 'a'}", f"b={tmp_path / 'missing'}"])
    error = capsys.readouterr().err
    assert "missing" in error and "NAME=FOLDER" in error
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit):
        stability.main([f"a={tmp_path / 'a'}", f"b={tmp_path / 'empty'}"])
    assert "no EneAD and Auto jobs" in capsys.readouterr().err


def test_the_report_shows_the_run_at_scale_and_whether_its_verdicts_hold(tmp_path):
    write_stage(tmp_path / "end_to_end", 1, 20, enead_ene_p=0.3)
    write_stage(tmp_path / "end_to_end_at_scale", 2, 60, enead_ene_p=0.85)
    summary = write_report(tmp_path)
    at_scale = summary["at_scale"]
    assert at_scale["frameworks"]["enead"]["overall"]["episodes"] == 60
    assert at_scale["targets"]["ene_p_reduction_vs_auto"]["verdict"] == "not met"
    assert summary["targets"]["ene_p_reduction_vs_auto"]["verdict"] == "met"
    report = (tmp_path / "report.md").read_text()
    assert "## End to end at scale (reproduce --full)" in report
    assert "on 60 test routes of 2 minutes" in report
    assert "| this run's end_to_end (20 routes) | at scale (60 routes) |" in report
    assert "**flipped**" in report
    assert (tmp_path / "tables" / "end_to_end_at_scale.csv").is_file()
    assert (tmp_path / "figures" / "claims_intervals_at_scale.png").stat().st_size > 5000
    # without the stage, no section and a null key
    (tmp_path / "b").mkdir()
    write_stage(tmp_path / "b" / "end_to_end", 1, 20, enead_ene_p=0.3)
    assert write_report(tmp_path / "b")["at_scale"] is None
    assert "End to end at scale" not in (tmp_path / "b" / "report.md").read_text()


def test_the_report_shows_the_requirements_at_scale_beside_the_default_stage(tmp_path):
    """reproduce --full's requirements_at_scale: A1..A8 on more routes, a table, CSV and
    figure of their own under the requirements section; summary.json key null without it."""
    rng = np.random.default_rng(3)
    write_stage(tmp_path / "end_to_end", 1, 10, enead_ene_p=0.3)
    for stage, routes in (("requirements", 11), ("requirements_at_scale", 50)):
        for index, threshold in enumerate((0.69, 0.70, 0.71), start=1):
            job = framework("enead", route_episodes(rng, routes, ene_p=0.3, ene_d=15.0))
            job["perception"]["requirement"] = threshold
            (tmp_path / stage / f"A{index}").mkdir(parents=True)
            (tmp_path / stage / f"A{index}" / "metrics.json").write_text(json.dumps(job))
    summary = write_report(tmp_path)
    at_scale = summary["requirements_at_scale"]
    assert list(at_scale) == ["A1", "A2", "A3"] and at_scale["A2"]["threshold"] == 0.70
    assert at_scale["A1"]["episodes"] == 50 and summary["requirements"]["A1"]["episodes"] == 11
    report = (tmp_path / "report.md").read_text()
    section = report.split("## Accuracy requirements A1..A8", 1)[1]
    assert "### At scale (`reproduce --full`'s requirements_at_scale stage)" in section
    assert "on 50 test routes of 2 minutes each" in section
    assert (tmp_path / "tables" / "requirements_at_scale.csv").is_file()
    assert (tmp_path / "figures" / "requirements_at_scale.png").stat().st_size > 5000
    (tmp_path / "b").mkdir()
    write_stage(tmp_path / "b" / "end_to_end", 1, 10, enead_ene_p=0.3)
    assert write_report(tmp_path / "b")["requirements_at_scale"] is None
