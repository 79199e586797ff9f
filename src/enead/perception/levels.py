"""Difficulty levels: one definition, cut once, stored in one artefact (``levels.json``).

A level is a property of the scene, measured from the detector's outputs:

1. Every scenario is scored by the labeller's *expected* vehicle NDS: the mean over ``draws``
   (R) independent emulator draws on its frames (a real detector is deterministic on a given
   image; one emulator draw is not).
2. A scenario's *kind* is what a camera sees of it (``group_by``: condition and severity by
   default; the density band is an option). A kind's difficulty is the mean expected NDS of
   its training scenarios: the labeller's NDS over scenes of that kind.
3. The kinds, sorted by that NDS (best first), are cut once, from the training scenarios,
   into ``count`` (k) levels (``cut``: at the widest NDS gaps by default): level 1 the
   easiest. Every scenario, test ones and driving routes included, takes its kind's level.

The scenarios stage writes the artefact; the classifier's labels, the tuning instances, the
driving env's route levels, the Oracle and the in-loop accuracy all read it
(:meth:`Levels.load`, or :func:`levels_for` which builds it once into the cache when no file is
given; a driving env given nothing reads the packaged default, :data:`DEFAULT_FILE`).
Nothing else computes levels. ``docs/classifier.md`` ("Difficulty levels") measures why
this definition and not single draws (the retest figures are in the artefact).
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from enead.config.schemas import spec

log = logging.getLogger(__name__)

FORMAT_VERSION = 1
ARTEFACT_KIND = "enead-levels"
KIND_FIELDS = ("condition", "severity", "density_band")
# the default settings' artefact, as +experiment=scenarios writes it at the default dataset
# (640 scenarios of 20 s, seed 0): what a driving env reads when it is given no levels
# (to refresh: copy <run dir>/levels.json of `python -m enead.train +experiment=scenarios`;
# tests/test_perception_difficulty.py fails while it is stale)
DEFAULT_FILE = Path(__file__).with_name("levels_default.json")
CUT_RULES = ("gaps", "natural", "equal")


class LevelsError(ValueError):
    """A levels.json that is missing, corrupt, or does not fit what reads it; names the file."""


@dataclass
class LevelSettings:
    labeller: str = spec("sparsebev", help="the unified detector whose NDS defines difficulty")
    count: int = spec(4, help="difficulty levels k (level 1 = easiest)", min=2, max=64)
    draws: int = spec(
        8,
        help="emulator draws R whose mean NDS scores a scenario (its expected NDS)",
        min=1,
        max=256,
    )
    group_by: list[str] = spec(
        ["condition", "severity"],
        help="the scene facts a camera sees that make a scenario's kind; a kind's level comes "
        "from the labeller's mean NDS over its training scenarios",
        choices=list(KIND_FIELDS),
    )
    cut: str = spec(
        "gaps",
        help="how the kinds, sorted by NDS, are cut into levels: `gaps` = at the widest NDS "
        "gaps between neighbouring kinds (the most reproducible boundaries), `natural` = least "
        "NDS variance within levels (1-D k-means, exact), `equal` = groups of as equal size "
        "as kind edges allow (the paper's equal groups)",
        choices=list(CUT_RULES),
    )
    min_share: float = spec(
        0.08,
        help="cut `gaps`: the least share of the training scenarios a level holds",
        min=0.0,
        max=0.5,
    )
    retest: bool = spec(
        True, help="rerun the labeller with other emulator seeds and report how many levels hold"
    )
    workers: int = spec(2, help="processes drawing the labeller (speed only)", min=1, max=64)
    file: str | None = spec(
        None,
        help="a levels.json that +experiment=scenarios wrote (make reproduce passes the "
        "scenarios stage's); null: cut from the run's scenario dataset (cached)",
    )

    def __post_init__(self) -> None:
        if not self.group_by:
            raise ValueError("group_by is empty: name at least one of " + ", ".join(KIND_FIELDS))
        if len(set(self.group_by)) != len(self.group_by):
            raise ValueError(f"group_by {self.group_by} repeats a field")


def kind_of(scenario, group_by: list[str] | tuple[str, ...]) -> str:
    """The kind of a scenario (a ScenarioSpec): its ``group_by`` facts joined by '/'."""
    return "/".join(str(getattr(scenario, name)) for name in group_by)


@dataclass
class Levels:
    """A loaded levels.json: the kind -> level table and every scenario's level."""

    path: Path | None
    data: dict[str, Any]

    @property
    def count(self) -> int:
        return int(self.data["levels"])

    @property
    def group_by(self) -> list[str]:
        return list(self.data["group_by"])

    def level_of(self, scenario) -> int:
        """The level of any scenario or route (a ScenarioSpec) by its kind. A kind no training
        scenario had takes the level of its coarser kind (the ``group_by`` prefix: condition
        and severity over every density band, then the condition), by the NDS cut points;
        with none of those known, the hardest level (as an uncertain classifier decides)."""
        group_by = self.group_by
        for depth in range(len(group_by), 0, -1):
            kind = kind_of(scenario, group_by[:depth])
            table = (
                self.data["kind_levels"]
                if depth == len(group_by)
                else (self.data.get("coarse_levels", {}).get(str(depth), {}))
            )
            if kind in table:
                return int(table[kind])
        return self.count

    def known(self, scenario) -> bool:
        """Whether the scenario's own kind had training scenarios (no fallback)."""
        return kind_of(scenario, self.group_by) in self.data["kind_levels"]

    def scenario_level(self, key: str) -> int:
        """The level of a dataset scenario by its key (its clip file's stem)."""
        try:
            return int(self.data["scenario_levels"][key])
        except KeyError:
            raise LevelsError(
                f"{self.path or 'levels'}: scenario {key!r} is not in this artefact: it was cut "
                "from another scenario dataset"
            ) from None

    def summary(self) -> dict[str, Any]:
        """What metrics.json of a consumer records about its levels."""
        keys = ("labeller", "levels", "draws", "group_by", "cut", "min_share", "per_level")
        return {k: self.data.get(k) for k in keys} | {
            "file": str(self.path) if self.path else None,
            "sha256": hashlib.sha256(self.path.read_bytes()).hexdigest() if self.path else None,
            "retest_agreement": (self.data.get("retest") or {}).get("agreement"),
        }

    @classmethod
    def load(cls, path: str | Path) -> Levels:
        path = Path(path)
        if not path.is_file():
            raise LevelsError(
                f"levels file {path} does not exist: `python -m enead.train "
                "+experiment=scenarios` writes one into its run directory"
            )
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as error:
            raise LevelsError(f"levels file {path} is not readable JSON: {error}") from None
        if not isinstance(data, dict) or data.get("kind") != ARTEFACT_KIND:
            raise LevelsError(f"{path}: not an EneAD levels file (kind {ARTEFACT_KIND!r})")
        if data.get("format_version") != FORMAT_VERSION:
            raise LevelsError(
                f"{path}: format {data.get('format_version')!r}; this EneAD reads {FORMAT_VERSION}"
            )
        for key in ("levels", "group_by", "kind_levels", "scenario_levels"):
            if key not in data:
                raise LevelsError(f"{path}: lacks {key!r}")
        bad = {k: v for k, v in data["kind_levels"].items() if not 1 <= int(v) <= data["levels"]}
        if bad:
            raise LevelsError(f"{path}: kind levels {bad} outside 1..{data['levels']}")
        return cls(path, data)

    def check(self, settings: LevelSettings, what: str, fingerprint: list[str]) -> None:
        """Refuse a file cut with other settings than the run's (names both), or by another
        labeller emulator than the run's zoo holds (``fingerprint``: stale levels)."""
        mine = {
            "min_share": settings.min_share,
            "labeller": settings.labeller,
            "levels": settings.count,
            "draws": settings.draws,
            "group_by": list(settings.group_by),
            "cut": settings.cut,
        }
        theirs = {k: self.data.get(k) for k in mine}
        if mine != theirs:
            raise LevelsError(
                f"{self.path}: cut with {theirs}, but {what} runs with levels {mine}: pass the "
                "same levels.* settings to both, or rebuild the file"
            )
        if self.data.get("labeller_fingerprint") != fingerprint:
            raise LevelsError(
                f"{self.path}: cut by another {settings.labeller} emulator than this run's "
                "zoo holds (its parameters changed since): rebuild the file with "
                "`python -m enead.train +experiment=scenarios`"
            )


def settings_key(
    settings: LevelSettings, scenario_keys: list[str], fingerprint: list[str], seed: int
) -> str:
    payload = {
        "settings": {k: v for k, v in asdict(settings).items() if k not in ("file", "workers")},
        "scenarios": scenario_keys,
        "labeller": fingerprint,
        "seed": seed,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]


def levels_for(
    records,
    zoo,
    settings: LevelSettings,
    seed: int,
    step_s: float,
    cache_dir: str | Path,
    what: str,
) -> Levels:
    """The run's levels: ``settings.file`` when given (checked against the run's settings),
    else cut from ``records`` once and cached under ``<cache_dir>/levels/`` (every job of a
    sweep reads the same file). ``what`` names the consumer in errors."""
    from enead.perception.difficulty import labeller_fingerprint
    from enead.perception.level_cut import build_levels
    from enead.utils.run import write_json_atomic

    fingerprint = labeller_fingerprint(zoo, settings.labeller)
    if settings.file:
        levels = Levels.load(settings.file)
        levels.check(settings, what, fingerprint)
        return levels
    key = settings_key(settings, [r.sha256 for r in records], fingerprint, seed)
    path = Path(cache_dir) / "levels" / f"{key}.json"
    if path.is_file():
        try:
            return Levels.load(path)
        except LevelsError as error:
            log.warning("%s; rebuilding it", error)
    log.info(
        "cutting %d difficulty levels from %d scenarios (%d draws of %s%s; once, cached)",
        settings.count,
        len(records),
        settings.draws,
        settings.labeller,
        ", and as many to retest" if settings.retest else "",
    )
    write_json_atomic(path, build_levels(records, zoo, settings, seed, step_s, fingerprint))
    return Levels.load(path)


def default_levels(settings: LevelSettings, zoo) -> Levels | None:
    """The packaged default artefact when the run's levels settings are the defaults' and its
    labeller emulator is the zoo's (else None: the caller cuts its own)."""
    from enead.perception.difficulty import labeller_fingerprint

    if settings.file or not DEFAULT_FILE.is_file():
        return None
    levels = Levels.load(DEFAULT_FILE)
    try:
        levels.check(settings, "this run", labeller_fingerprint(zoo, settings.labeller))
    except LevelsError:
        return None
    return levels
