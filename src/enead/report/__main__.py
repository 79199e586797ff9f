"""``python -m enead.report reports/<run>``: (re)write a reproduction run's report.md,
summary.json, figures/ and tables/ from its stage folders (enead.report.end_to_end)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from enead.report.end_to_end import write_report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m enead.report", description=__doc__)
    parser.add_argument("run", help="a reproduction run folder (reports/<run>/)")
    args = parser.parse_args(argv)
    root = Path(args.run)
    if not root.is_dir():  # bad input: exit 2 (docs/cli.md), as argparse's own errors
        parser.exit(
            2, f"error: {root} is not a folder; expected reports/<run>/ of make reproduce\n"
        )
    stage_folders = [p for p in root.iterdir() if (p / "stage.json").is_file()]
    if not stage_folders:
        parser.exit(
            2,
            f"error: {root} holds no stage of a reproduction (no <stage>/stage.json): expected "
            "reports/<run>/ of make reproduce; nothing written\n",
        )
    stages_path = root / "stages.json"
    stages = json.loads(stages_path.read_text()) if stages_path.is_file() else None
    write_report(root, stages)
    print(f"report: {root / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
