"""Ablations: variants of one decision experiment against a baseline, paired by seed and route.

A decision multirun whose jobs differ in their overrides (``seed=0,1,2
decision.agent.gamma=0.9,0.99``, for example) is an ablation: a job's *variant* is the
overrides that vary across the sweep, without ``seed``. Each variant's test episodes are
paired with the baseline variant's by training seed, band, route and episode seed (the same
routes, the same perception draws, the same training seed), so a resample draws whole
(seed, route) pairs and the interval covers the routes and the seeds the sweep trained.

Per variant: its collided routes with their exact (Clopper-Pearson) interval, and against the
baseline the differences in collided share, TTC-R, AC and DEC and the change of VEL, each with
its paired 95 % bootstrap interval (enead.report.intervals) and what the interval says:
"lower" or "higher" when it excludes 0, else "not distinguishable". The same for the drives
on ground truth and under the safety shield where the jobs kept those episodes. A
decision_gym multirun (its jobs' metrics name an ``env_id``) compares the mean greedy return
instead, its evaluation episodes paired by training seed and episode seed.

    python -m enead.report.ablation SWEEP_DIR --baseline OVERRIDES  # -> SWEEP_DIR/ablation.md
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import yaml
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from enead.report import intervals
from enead.report.claims import usable
from enead.report.markdown import cell, table
from enead.report.table import value_at
from enead.utils.run import atomic_target

# (metrics.json key of the episodes, what they are)
DRIVES = (
    ("episodes", "perturbed perception"),
    ("test_ground_truth.episodes", "ground truth"),
    ("test_shielded.episodes", "under the safety shield"),
)
# metric, comparison, label: the comparisons of each variant with the baseline
COMPARED = (
    ("collision_share", "difference", "collided routes (share)"),
    ("ttc_r", "difference", "TTC-R (%)"),
    ("vel", "pct_change", "VEL (change, %)"),
    ("ac", "difference", "AC (m/s^3)"),
    ("dec", "difference", "DEC (m/s^2)"),
)
LOWER, HIGHER = "lower", "higher"
# decision_gym's runs (enead.decision.gym_experiment): one drive, the mean return
GYM_DRIVES = (("episodes", "greedy evaluation episodes"),)
GYM_COMPARED = (("return", "difference", "mean return"),)


def _is_gym(variants: dict[str, list[dict[str, Any]]]) -> bool:
    return all("env_id" in m for jobs in variants.values() for m in jobs)


def _job_folders(sweep_dir: Path) -> list[Path]:
    return sorted(
        (p for p in sweep_dir.iterdir() if p.is_dir() and (p / ".hydra/overrides.yaml").is_file()),
        key=lambda p: (not p.name.isdigit(), int(p.name) if p.name.isdigit() else 0, p.name),
    )


def load_variants(sweep_dir: Path) -> tuple[dict[str, list[dict[str, Any]]], list[str]]:
    """{variant: [metrics.json of its jobs]} and the folders of jobs that left no metrics."""
    folders = _job_folders(sweep_dir)
    if not folders:
        raise FileNotFoundError(f"{sweep_dir}: no job folders with .hydra/overrides.yaml")
    overrides = {
        f: yaml.safe_load((f / ".hydra/overrides.yaml").read_text()) or [] for f in folders
    }
    shared = set.intersection(*(set(o) for o in overrides.values()))
    variants: dict[str, list[dict[str, Any]]] = {}
    missing = []
    for folder in folders:
        path = folder / "metrics.json"
        if not path.is_file():
            missing.append(folder.name)
            continue
        varying = [o for o in overrides[folder] if o not in shared and not o.startswith("seed=")]
        variants.setdefault(" ".join(varying) or "(none)", []).append(json.loads(path.read_text()))
    return variants, missing


def _episodes(metrics: dict[str, Any], key: str) -> list[dict[str, Any]]:
    # the training seed joins the pairing key: the same route of another seed is another pair
    episodes = value_at(metrics, key)
    episodes = (episodes or []) if "env_id" in metrics else usable(episodes)
    return [{**e, "seed": (metrics.get("seed"), e.get("seed"))} for e in episodes]


def _training_seed(episode: dict[str, Any]) -> Any:
    return episode["seed"][0]  # (training seed, episode seed): see _episodes


def reading(ci95: list[float | None]) -> str | None:
    """What a difference's interval says against 0: lower or higher where it excludes 0,
    else not distinguishable (an interval ending at 0, or [0, 0] where every pair is equal,
    is not a difference; before 2026-12-25 either read as lower); None without one."""
    if intervals.verdict(ci95, 0.0, "<=") is None:
        return None
    low, high = ci95
    return LOWER if high < 0.0 else HIGHER if low > 0.0 else intervals.UNDECIDED


def ablation(variants: dict[str, list[dict[str, Any]]], baseline: str) -> dict[str, Any]:
    """{"kind": "driving" | "gym", drive: {variant: {runs, routes, collisions, share_ci95,
    against_baseline}}}."""
    if baseline not in variants:
        raise ValueError(
            f"baseline {baseline!r} is not a variant of the sweep; allowed: {list(variants)}"
        )
    gym = _is_gym(variants)
    drives, compared = (GYM_DRIVES, GYM_COMPARED) if gym else (DRIVES, COMPARED)
    out: dict[str, Any] = {"kind": "gym" if gym else "driving"}
    for key, _ in drives:
        pooled = {
            name: [e for m in jobs for e in _episodes(m, key)] for name, jobs in variants.items()
        }
        reference = pooled[baseline]
        if not reference:
            continue
        drive = {}
        for name, episodes in pooled.items():
            if not episodes:
                continue
            entry: dict[str, Any] = {"runs": len(variants[name]), "routes": len(episodes)}
            if not gym:
                count = sum(int(e["collided"]) for e in episodes)
                entry["collisions"] = count
                entry["share_ci95"] = intervals.share_interval(count, len(episodes))
            entry.update({m: intervals.pooled(episodes, m) for m, _, _ in compared})
            if name != baseline:
                entry["against_baseline"] = {}
                for metric, comparison, _ in compared:
                    result = intervals.compare(episodes, reference, metric, comparison)
                    seeds = intervals.compare_over_clusters(
                        episodes, reference, metric, comparison, _training_seed
                    )
                    entry["against_baseline"][metric] = {
                        **result,
                        "reading": reading(result["ci95"]),
                        "over_seeds": {**seeds, "reading": reading(seeds["ci95"])},
                    }
            drive[name] = entry
        out[key] = drive
    return out


def _seeds(count: int) -> str:
    return f"{count} seed" + ("" if count == 1 else "s")


def _interval(ci95: list[float | None]) -> str:
    return f"[{cell(ci95[0], '.3f')}, {cell(ci95[1], '.3f')}]"


def ablation_lines(result: dict[str, Any], baseline: str) -> list[str]:
    """The markdown tables: per drive, each variant's figures, then its comparisons."""
    lines = []
    gym = result.get("kind") == "gym"
    drives, compared = (GYM_DRIVES, GYM_COMPARED) if gym else (DRIVES, COMPARED)
    for key, what in drives:
        drive = result.get(key)
        if not drive:
            continue
        lines += [f"## {what.capitalize() if gym else 'Test routes, ' + what}", ""]
        lines += _figures(drive, baseline, gym)
        rows = []
        for name, entry in drive.items():
            for metric, _, label in compared:
                c = entry.get("against_baseline", {}).get(metric)
                if c is None:
                    continue
                seeds = c.get("over_seeds") or {"ci95": [None, None], "clusters": 0}
                rows.append(
                    [
                        f"`{name}`",
                        label,
                        cell(c["estimate"], ".3f"),
                        _interval(c["ci95"]),
                        str(c["pairs"]),
                        c["reading"] or "-",
                        f"{_interval(seeds['ci95'])} ({_seeds(seeds['clusters'])})",
                        seeds.get("reading") or "-",
                    ]
                )
        if rows:
            header = ["variant", "against the baseline", "estimate", "95 % interval, networks"]
            header += ["pairs", "reading", "95 % interval over training seeds", "reading"]
            lines += table(header, rows)
    paired = (
        "training seed and episode seed" if gym else "training seed, band, route and episode seed"
    )
    exact = "" if gym else ", a collided share's own interval is exact (Clopper-Pearson)"
    lines.append(
        f"Paired by {paired}. 'networks': paired bootstrap (BCa) over those pairs, a verdict on "
        "the trained networks; 'over training seeds': a two-level bootstrap (seeds, then pairs "
        f"within them), a verdict on the recipe, crude below 5 seeds{exact}. "
        "'lower' / 'higher': the interval excludes 0."
    )
    return lines


def _figures(drive: dict[str, Any], baseline: str, gym: bool) -> list[str]:
    """Each variant's own figures: its mean return, or its collisions and driving metrics."""
    rows = []
    for name, entry in drive.items():
        label = f"`{name}`" + (" (baseline)" if name == baseline else "")
        if gym:
            rows.append(
                [label, str(entry["runs"]), str(entry["routes"]), cell(entry["return"], ".3f")]
            )
            continue
        rows.append(
            [
                label,
                str(entry["runs"]),
                f"{entry['collisions']} / {entry['routes']} {_interval(entry['share_ci95'])}",
                *(cell(entry[m], ".2f") for m in ("ttc_r", "vel", "ac", "dec")),
            ]
        )
    if gym:
        return table(["variant", "runs", "episodes", "mean return"], rows)
    header = ["variant", "runs", "collided routes [95 % CI of the share]", "TTC-R (%)"]
    return table(header + ["VEL (m/s)", "AC (m/s^3)", "DEC (m/s^2)"], rows)


def write(sweep_dir: Path, baseline: str) -> Path:
    """SWEEP_DIR/ablation.md and ablation.json; returns the markdown's path."""
    variants, missing = load_variants(sweep_dir)
    result = ablation(variants, baseline)
    lines = [f"# Ablation against `{baseline}`", "", f"Sweep: `{sweep_dir}`.", ""]
    if missing:
        lines += [f"Jobs without metrics.json (left out): {', '.join(missing)}.", ""]
    lines += ablation_lines(result, baseline)
    markdown = sweep_dir / "ablation.md"
    with atomic_target(sweep_dir / "ablation.json") as tmp:
        tmp.write_text(
            json.dumps({"baseline": baseline, "missing": missing, **result}, indent=1, default=str)
        )
    with atomic_target(markdown) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return markdown


class AblationTable(Callback):
    """A Hydra callback (conf/hydra/callbacks/ablation.yaml): the ablation of the multirun
    against ``baseline`` when it ends."""

    def __init__(self, baseline: str) -> None:
        self.baseline = baseline

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        if sweep_dir.is_dir():
            write(sweep_dir, self.baseline)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep_dir", type=Path, help="a decision multirun's folder")
    parser.add_argument("--baseline", required=True, help="the baseline variant's overrides")
    args = parser.parse_args(argv)
    try:
        print(write(args.sweep_dir, args.baseline).read_text())
    except (FileNotFoundError, ValueError) as error:
        parser.exit(2, f"error: {error}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
