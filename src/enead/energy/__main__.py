"""``python -m enead.energy TRACE.csv [--params FILE] [--json]``: Ene-D of a speed trace.

TRACE.csv is in SUMO's driving-cycle form (see enead.energy.cycle); FILE is a YAML mapping of
vehicle energy parameters (the fields of conf/energy/kia_soul_ev.yaml; missing ones keep
SUMO's defaults).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from omegaconf import OmegaConf

from enead.config import ConfigError, VehicleEnergyParams, validate_node
from enead.energy.cycle import CycleFormatError, read_driving_cycle


def load_params(path: str | None) -> VehicleEnergyParams:
    if path is None:
        return VehicleEnergyParams()
    file = Path(path)
    if not file.is_file():
        raise ConfigError(f"--params {path}: no such file")
    try:
        node = OmegaConf.load(file)
    except Exception as error:  # yaml's errors carry the line
        raise ConfigError(f"--params {path}: not valid YAML ({error})") from None
    node.pop("defaults", None)
    return validate_node(node, VehicleEnergyParams, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m enead.energy",
        description="Driving energy (Ene-D, SUMO's electric-vehicle model) of a speed trace "
        "given in SUMO's driving-cycle form: time [s]; speed [m/s]; optional acceleration "
        "[m/s^2]; optional slope [deg] (';' or ',' separated, optional header).",
    )
    parser.add_argument("trace", help="driving-cycle CSV file")
    parser.add_argument("--params", help="YAML file of vehicle energy parameters")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    try:
        params = load_params(args.params)
        energy = read_driving_cycle(args.trace).energy(params)
    except (CycleFormatError, ConfigError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    summary = energy.summary()
    if args.json:
        clean = {
            k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in summary.items()
        }
        print(json.dumps({"trace": args.trace, **clean}))
        return 0
    print(f"Ene-D of {args.trace} (SUMO electric-vehicle model; {params.source})")
    # "z": a value that rounds to zero prints 0.000, not -0.000 (Python >= 3.11)
    print(f"  distance       {summary['distance_km']:z.4f} km in {summary['duration_s']:.1f} s")
    print(f"  consumed       {summary['consumed_wh']:z.3f} Wh")
    print(f"  regenerated    {summary['regenerated_wh']:z.3f} Wh")
    print(f"  net            {summary['net_wh']:z.3f} Wh")
    print(f"  per distance   {summary['kwh_per_100km']:z.3f} kWh/100 km")
    return 0


if __name__ == "__main__":
    sys.exit(main())
