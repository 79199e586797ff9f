"""Would several egos in one SUMO simulation (issue 20's batched world) lower SUMO's cost
per ego? SUMO's sublane step with N traffic groups of 17 vehicles, on one edge or on N.

    .venv/bin/python tests/benchmarks/sumo_batching.py [frames] [--groups 1,2,4,8,16]
        [--resolution 3.5]

Each group is the traffic of one ego's window (17 cars over 3 lanes, 50 m apart), the
groups 1.5 km apart on one 20-km edge, or each on its own parallel edge (a network of N
highways). ``libsumo.simulationStep`` alone is timed over ``frames`` steps after 40 to
settle, at a sublane resolution (3.5 m by default: one sublane per lane, as the driving env
runs SUMO; the world's own default is 0.4 m) and without the sublane model. Prints
milliseconds per step and per group: a batched world pays only if the cost per group falls
as groups are added.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

from enead.utils.sumo import sumo_binary, sumo_environment, use_wheel_sumo_home

CARS = '<vType id="car" accel="2.6" decel="4.5" sigma="0.5" length="4.5" maxSpeed="36"/>'


def network(folder: Path, edges: int) -> Path:
    """``edges`` straight 20-km highways of 3 lanes, 500 m apart."""
    nodes, links = folder / "n.nod.xml", folder / "n.edg.xml"
    nodes.write_text(
        "<nodes>"
        + "".join(
            f'<node id="s{i}" x="0" y="{i * 500}"/><node id="e{i}" x="20000" y="{i * 500}"/>'
            for i in range(edges)
        )
        + "</nodes>"
    )
    links.write_text(
        "<edges>"
        + "".join(f'<edge id="h{i}" from="s{i}" to="e{i}" priority="10"/>' for i in range(edges))
        + "</edges>"
    )
    out = folder / f"net_{edges}.net.xml"
    subprocess.run(
        [
            str(sumo_binary("netconvert")),
            *("--node-files", str(nodes), "--edge-files", str(links)),
            *("--default.lanenumber", "3", "--default.lanewidth", "3.5"),
            *("--default.speed", "33.33", "--no-turnarounds", "true", "--output-file", str(out)),
        ],
        check=True,
        capture_output=True,
        env=sumo_environment(),
    )
    return out


def step_cost_ms(
    folder: Path, groups: int, separate: bool, frames: int, resolution: str | None
) -> float:
    import libsumo

    edges = groups if separate else 1
    net = network(folder, edges)
    routes = "".join(f'<route id="r{i}" edges="h{i}"/>' for i in range(edges))
    additional = folder / "cars.add.xml"
    additional.write_text(f"<additional>{CARS}{routes}</additional>")
    arguments = [str(sumo_binary("sumo")), "--net-file", str(net)]
    arguments += ["--additional-files", str(additional), "--step-length", "0.05", "--seed", "1"]
    arguments += ["--no-warnings", "true", "--collision.action", "warn", "--time-to-teleport", "-1"]
    if resolution:
        arguments += ["--lateral-resolution", resolution]
    libsumo.start(arguments)
    try:
        for g in range(groups):
            base = 500 if separate else 500 + g * 1500
            for k in range(17):
                libsumo.vehicle.add(
                    f"v{g}_{k}",
                    f"r{g if separate else 0}",
                    typeID="car",
                    departLane=str(k % 3),
                    departPos=str(base + (k // 3) * 50),
                    departSpeed="25",
                )
        for _ in range(40):
            libsumo.simulationStep()
        started = time.perf_counter()
        for _ in range(frames):
            libsumo.simulationStep()
        return (time.perf_counter() - started) / frames * 1000.0
    finally:
        libsumo.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("frames", type=int, nargs="?", default=400)
    parser.add_argument("--groups", default="1,2,4,8,16")
    parser.add_argument("--resolution", default="3.5", help="SUMO's --lateral-resolution, m")
    args = parser.parse_args()
    use_wheel_sumo_home()
    print("| sublane model | edges | groups | ms per step | ms per group |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as scratch:
        for resolution in (args.resolution, None):
            for separate in (False, True):
                for groups in (int(g) for g in args.groups.split(",")):
                    ms = step_cost_ms(Path(scratch), groups, separate, args.frames, resolution)
                    edges = "one per group" if separate else "one"
                    print(
                        f"| {f'{resolution} m' if resolution else 'off'} | {edges} | {groups} "
                        f"| {ms:.3f} "
                        f"| {ms / groups:.3f} |",
                        flush=True,
                    )


if __name__ == "__main__":
    main()
