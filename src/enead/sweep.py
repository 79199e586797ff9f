"""``python -m enead.sweep NAME [overrides]``: run the multirun recipe sweeps/NAME.yaml.

A recipe names an experiment and the sweep overrides in Hydra's grammar (``key=a,b``,
``range(...)``, ``choice(...)``, ``hydra/launcher=joblib``, ...); this runs
``python -m enead.train -m +experiment=EXPERIMENT <recipe overrides> <your overrides>``, so
your overrides (``+smoke=ci``, ``hydra.sweep.dir=DIR``, another launcher) come last and win.
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys

from omegaconf import OmegaConf

from enead.config import sweeps_dir


def available() -> list[str]:
    return sorted(p.stem for p in sweeps_dir().glob("*.yaml"))


class RecipeError(ValueError):
    """An unknown recipe name or a malformed recipe file (bad input: exit 2)."""


def command(name: str, extra: list[str]) -> list[str]:
    path = sweeps_dir() / f"{name}.yaml"
    if not path.is_file():
        raise RecipeError(
            f"no sweep {name!r} in {sweeps_dir()}; available: {', '.join(available())}"
        )
    recipe = OmegaConf.load(path)
    unknown = set(recipe) - {"experiment", "overrides"}
    if unknown or "experiment" not in recipe:
        raise RecipeError(
            f"{path}: a recipe has 'experiment' and optional 'overrides' keys only"
            + (f" (unknown: {sorted(unknown)})" if unknown else "")
        )
    # unresolved: an override may carry an interpolation for the job (hydra.sweep.subdir)
    overrides = [str(o) for o in OmegaConf.to_container(recipe, resolve=False).get("overrides", [])]
    return [
        sys.executable,
        "-m",
        "enead.train",
        "-m",
        f"+experiment={recipe.experiment}",
        *overrides,
        *extra,
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m enead.sweep",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("name", nargs="?", help="recipe name (sweeps/NAME.yaml)")
    parser.add_argument("overrides", nargs="*", help="more Hydra overrides, applied last")
    parser.add_argument("--print", action="store_true", help="print the command, run nothing")
    args = parser.parse_args(argv)
    if args.name is None:
        print("sweeps: " + ", ".join(available()))
        return 0
    try:
        cmd = command(args.name, args.overrides)
    except RecipeError as error:
        parser.exit(2, f"error: {error}\n")
    print(shlex.join(["python", *cmd[1:]]), flush=True)
    if args.print:
        return 0
    return subprocess.run(cmd).returncode


if __name__ == "__main__":
    sys.exit(main())
