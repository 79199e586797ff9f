"""``make reproduce``: runs the stages that exist, caches finished ones, fakes none."""

from __future__ import annotations

import json

from enead.reproduce import STAGES, main, stage_built


def test_runs_built_stages_caches_them_and_lists_the_rest(tmp_path, capsys):
    assert main(["--smoke", "--reports", str(tmp_path)]) == 0
    first = capsys.readouterr().out
    built = [s for s in STAGES if stage_built(s)]
    assert built and all(f"{s.name}: done" in first for s in built)
    for stage in built:
        metrics = json.loads((tmp_path / "smoke" / stage.name / "metrics.json").read_text())
        assert metrics["smoke"] is True
    # the tuning stage's dictionary reads back as one configuration per level, for the zoo
    from enead.config import compose_groups
    from enead.perception.configuration import Configuration
    from enead.tuning.dictionary import configurations_by_level

    dictionary = next((tmp_path / "smoke" / "tuning").rglob("dictionary.yaml"))
    zoo = compose_groups("perception")[1]["perception"]
    by_level = configurations_by_level(dictionary, 0.74)
    assert len(by_level) == 2  # +smoke=ci tunes two levels
    for knobs in by_level:
        Configuration.from_knobs(knobs, zoo)
    # ... and the decision stage drove each test route with its level's answer from it
    decision = json.loads((tmp_path / "smoke" / "decision" / "metrics.json").read_text())
    for episode in decision["episodes"]:
        assert episode["configuration"] == by_level[episode["level"] - 1]
    report = (tmp_path / "smoke" / "report.md").read_text()
    for stage in STAGES:
        expected = "done" if stage in built else "not built yet"
        assert f"| {stage.name} | {expected} |" in report
        if stage not in built:  # never faked: no folder, no metrics
            assert not (tmp_path / "smoke" / stage.name).exists()
    assert main(["--smoke", "--reports", str(tmp_path)]) == 0
    second = capsys.readouterr().out
    assert all(f"{s.name}: cached" in second for s in built)
