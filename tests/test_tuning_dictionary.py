"""The configuration dictionary as downstream stages read it: level -> configuration."""

from __future__ import annotations

import pytest
import yaml

from enead.tuning.dictionary import configurations_by_level


def write(path, instances) -> str:
    path.write_text(yaml.safe_dump({"instances": instances}))
    return str(path)


def instance(level: int, skip_at_074: int) -> dict:
    answers = {"0.7": {"tune.model": "sparsebev", "tune.skip": 9, "tune.interpolation": "linear"}}
    answers["0.74"] = {
        "tune.model": "bevfusion_e",
        "tune.skip": skip_at_074,
        "tune.interpolation": "linear",
    }
    return {"overrides": [f"tune.level={level}"], "dictionary": answers}


def test_levels_in_order_at_the_requirement(tmp_path):
    path = write(tmp_path / "dictionary.yaml", [instance(2, 3), instance(1, 9)])
    assert configurations_by_level(path, 0.74) == [
        {"model": "bevfusion_e", "skip": 9, "interpolation": "linear"},
        {"model": "bevfusion_e", "skip": 3, "interpolation": "linear"},
    ]
    assert configurations_by_level(path, 0.70)[0]["model"] == "sparsebev"


def test_bad_dictionaries_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no configuration dictionary"):
        configurations_by_level(tmp_path / "missing.yaml", 0.74)
    path = write(tmp_path / "a.yaml", [instance(1, 9)])
    with pytest.raises(
        ValueError, match=r"no configuration for requirement 0.8; it has \[0.7, 0.74\]"
    ):
        configurations_by_level(path, 0.8)
    path = write(tmp_path / "b.yaml", [instance(1, 9), instance(3, 0)])
    with pytest.raises(ValueError, match=r"levels \[1, 3\]"):
        configurations_by_level(path, 0.74)
    path = write(tmp_path / "c.yaml", [{"overrides": ["tune.model=x"], "dictionary": {}}])
    with pytest.raises(ValueError, match="no level override"):
        configurations_by_level(path, 0.74)
    (tmp_path / "d.yaml").write_text("just text")
    with pytest.raises(ValueError, match="not a tuning dictionary"):
        configurations_by_level(tmp_path / "d.yaml", 0.74)


@pytest.mark.parametrize("cut", ["line end", "mid token"])
def test_a_truncated_dictionary_is_named_with_what_is_missing(tmp_path, cut):
    """A dictionary.yaml cut short (an interrupted copy): before, an AttributeError
    ("'NoneType' object has no attribute 'items'") or a YAML error about "<unicode string>"."""
    # the sweeper's order: overrides, then the dictionary
    whole = yaml.safe_dump({"instances": [instance(1, 9), instance(2, 3)]}, sort_keys=False)
    at = whole.index("dictionary:", whole.index("tune.level=2"))
    if cut == "line end":  # "dictionary:" with nothing under it
        text = whole[: whole.index("\n", at) + 1]
    else:  # inside the quoted requirement of its second answer
        text = whole[: whole.index("'0.74", at) + 4]
    path = tmp_path / "dictionary.yaml"
    path.write_text(text)
    with pytest.raises(ValueError) as error:
        configurations_by_level(path, 0.74)
    message = str(error.value)
    assert str(path) in message and "<unicode string>" not in message
    if cut == "line end":
        assert "instance 1 is incomplete" in message


def test_requirements_met_per_level_by_hand(tmp_path):
    import json

    from enead.tuning.dictionary import requirements_met

    def instance(level, values):
        history = [{"status": "ok", "values": {"flops": 1.0, "nds": v}} for v in values]
        history.append({"status": "failed", "values": {"flops": 1.0, "nds": 0.99}})
        return {"overrides": [f"tune.level={level}"], "history": history,
                "dictionary": {"0.5": {}, "0.6": {}, "0.7": {}}}  # fmt: skip

    path = tmp_path / "optimization_results.json"
    results = {"objectives": {"flops": "minimize", "nds": "maximize"},
               "instances": [instance(2, [0.55, 0.61]), instance(1, [0.4, 0.72])]}  # fmt: skip
    path.write_text(json.dumps(results))
    assert requirements_met(path) == {
        1: {"met": [0.5, 0.6, 0.7], "of": 3, "best": 0.72},
        2: {"met": [0.5, 0.6], "of": 3, "best": 0.61},  # a failed job measures nothing
    }
