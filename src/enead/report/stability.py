"""Do the end-to-end verdicts hold on another sample? The claims of several end-to-end
stage folders side by side (issue #20's stable-verdicts check).

    python -m enead.report.stability NAME=FOLDER NAME=FOLDER [...] [--out FILE.md]

FOLDER is an end-to-end stage folder, one job folder per framework (``make reproduce``'s
``end_to_end``, ``reproduce --full``'s ``end_to_end_at_scale``, or a sweep of the
``end_to_end`` recipe on other routes). Each claim is judged in each sample as the report
judges it (enead.report.summary.compare_frameworks: paired 95 % intervals), and across
the samples it is

- **stable**: the same verdict in every sample;
- **weakened**: a verdict in some samples, *not distinguishable* in others (no contradiction:
  a sample too small or an effect near the bound);
- **flipped**: *met* in one sample and *not met* in another (the verdict depends on the
  sample: the claim cannot be made at these sizes).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from enead.report.claims import LABELS, interval_panels, interval_text
from enead.report.markdown import table

BANDED = ("ene_p_reduction_vs_auto", "dr_increase_vs_auto_pct")


def claim_intervals(targets: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """{claim label: its interval record (verdict, estimate, ci95, pairs)}: the banded
    claims one row per band, the others one row."""
    rows = {}
    for key, label in LABELS.items():
        interval = (targets.get(key) or {}).get("interval")
        if not interval:
            continue
        if key in BANDED:
            for band, claim in interval.get("bands", {}).items():
                rows[f"{label}, {band}"] = claim
        else:
            rows[label] = interval
    collisions = (targets.get("no_collisions") or {}).get("interval")
    if collisions:
        # a share whose claim is none: its bound is 0
        rows["EneAD's collided share (claim: none)"] = {
            **collisions,
            "estimate": collisions["share"],
            "bound": 0.0,
        }
    return rows


def agreement(verdicts: list[str | None]) -> str:
    """stable, weakened or flipped (module docstring); ``-`` when a sample lacks it."""
    if None in verdicts:
        return "-"
    if len(set(verdicts)) == 1:
        return "stable"
    if {"met", "not met"} <= set(verdicts):
        return "flipped"
    return "weakened"


def compare(samples: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per claim: each sample's interval record and the samples' agreement.
    ``samples``: {name: the targets of compare_frameworks}."""
    by_sample = {name: claim_intervals(targets) for name, targets in samples.items()}
    labels = list(dict.fromkeys(label for rows in by_sample.values() for label in rows))
    rows = []
    for label in labels:
        records = {name: rows.get(label) for name, rows in by_sample.items()}
        verdicts = [None if r is None else r.get("verdict") for r in records.values()]
        rows.append({"claim": label, "samples": records, "agreement": agreement(verdicts)})
    return rows


def markdown(rows: list[dict[str, Any]], sizes: dict[str, int]) -> list[str]:
    names = list(sizes)
    header = ["claim"] + [f"{n} ({sizes[n]} routes)" for n in names] + ["across the samples"]
    cells = []
    for row in rows:
        cell_texts = []
        for name in names:
            record = row["samples"].get(name)
            cell_texts.append(
                "-" if record is None else f"{record.get('verdict')}: {interval_text(record)}"
            )
        cells.append([row["claim"], *cell_texts, f"**{row['agreement']}**"])
    counts = {a: sum(r["agreement"] == a for r in rows) for a in ("stable", "weakened", "flipped")}
    return table(header, cells) + [
        f"{counts['stable']} stable, {counts['weakened']} weakened, {counts['flipped']} "
        "flipped. Each cell: the sample's verdict and its paired 95 % interval (BCa bootstrap "
        "over the routes both frameworks drove; Clopper-Pearson for the collided share). "
        "*stable*: the same verdict in every sample; *weakened*: a verdict in some, *not "
        "distinguishable* in others; *flipped*: met in one, not met in another.",
        "",
    ]


def premises_markdown(samples: dict[str, dict[str, Any]]) -> list[str]:
    """Whether each claim's premises (summary.json ``targets.<claim>.rests_on``) hold in
    each sample: holds, fails, or not measured."""
    names, state = list(samples), {True: "holds", False: "**fails**", None: "not measured"}
    rows: dict[tuple[str, str], dict[str, str]] = {}
    for name, targets in samples.items():
        for key, target in targets.items():
            for premise in target.get("rests_on", []):
                row = rows.setdefault((LABELS.get(key, key), premise["premise"]), {})
                row[name] = state[premise["holds"]]
    if not rows:
        return []
    cells = [[claim, text, *(v.get(n, "-") for n in names)] for (claim, text), v in rows.items()]
    return [
        "What each verdict rests on beyond its routes, per sample:",
        "",
        *table(["claim", "premise", *names], cells),
    ]


def plot(path: Path, rows: list[dict[str, Any]]) -> None:
    """One panel per claim: each sample's estimate and 95 % interval against the claim's
    bound (enead.report.claims.interval_panels)."""
    panels = []
    for row in rows:
        samples = {n: r for n, r in row["samples"].items() if r and r["ci95"][0] is not None}
        bound = next((r.get("bound") for r in samples.values()), None)
        panels.append((f"{row['claim']}\n{row['agreement']}", samples, bound))
    interval_panels(path, panels, (3.8, 2.2))


def main(argv: list[str] | None = None) -> int:
    from enead.report.summary import compare_frameworks
    from enead.utils.run import write_json_atomic

    parser = argparse.ArgumentParser(
        prog="python -m enead.report.stability", description=__doc__.splitlines()[0]
    )
    parser.add_argument("samples", nargs="+", help="NAME=FOLDER, two or more")
    parser.add_argument("--out", type=Path, default=None, help="write the table here (.md)")
    parser.add_argument("--figure", type=Path, default=None, help="draw the intervals (.png)")
    parser.add_argument(
        "--json", type=Path, default=None, help="each sample's comparison, as summary.json has it"
    )
    args = parser.parse_args(argv)
    folders = {}
    for text in args.samples:
        name, sep, folder = text.partition("=")
        if not sep or not name or not Path(folder).is_dir():
            parser.error(f"{text!r}: expected NAME=FOLDER with FOLDER an end-to-end stage folder")
        folders[name] = Path(folder)
    if len(folders) < 2:
        parser.error("give two or more samples")
    comparisons = {name: compare_frameworks(folder) for name, folder in folders.items()}
    for name, comparison in comparisons.items():
        if not comparison["targets"]:
            parser.error(f"{folders[name]}: no EneAD and Auto jobs with episodes to compare")
    sizes = {
        name: c["frameworks"]["enead"]["overall"]["episodes"] for name, c in comparisons.items()
    }
    rows = compare({n: c["targets"] for n, c in comparisons.items()})
    premises = premises_markdown({n: c["targets"] for n, c in comparisons.items()})
    text = "\n".join(markdown(rows, sizes) + premises) + "\n"
    for path in (args.out, args.figure, args.json):
        if path:
            path.parent.mkdir(parents=True, exist_ok=True)
    if args.out:
        args.out.write_text(text)
    if args.figure:
        plot(args.figure, rows)
    if args.json:
        write_json_atomic(args.json, comparisons)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
