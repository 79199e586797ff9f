"""The highway network: built by SUMO's netconvert from the plain XML kept in the package.

Nothing generated is committed: each (lane count, lane width) variant is built once into the
cache, atomically, under a name that hashes its inputs and SUMO's version.
"""

from __future__ import annotations

import hashlib
import subprocess
import xml.etree.ElementTree as ElementTree
from functools import cache
from pathlib import Path

from enead.utils.run import atomic_target
from enead.utils.sumo import sumo_binary, sumo_environment

DATA = Path(__file__).with_name("data")
PLAIN_XML = (DATA / "highway.nod.xml", DATA / "highway.edg.xml")
EDGE_ID = "highway"


class SumoStartError(RuntimeError):
    """SUMO could not load its inputs; the message carries SUMO's own."""


@cache
def sumo_version() -> str:
    done = subprocess.run(
        [str(sumo_binary("sumo")), "--version"],
        capture_output=True,
        text=True,
        env=sumo_environment(),
        timeout=60,
    )
    return done.stdout.splitlines()[0].strip() if done.stdout else "unknown"


def network_path(lanes: int, lane_width_m: float, cache_dir: Path) -> Path:
    """The built network for ``lanes`` lanes (built now if missing)."""
    if lanes < 2:
        raise ValueError(f"a highway needs at least 2 lanes, got {lanes}")
    options = [
        "--default.lanenumber",
        str(lanes),
        "--default.lanewidth",
        f"{lane_width_m:g}",
        "--default.speed",
        "33.33",
        "--no-turnarounds",
        "true",
    ]
    digest = hashlib.sha256(sumo_version().encode())
    for path in PLAIN_XML:
        digest.update(path.read_bytes())
    digest.update(" ".join(options).encode())
    target = Path(cache_dir) / "networks" / f"highway_{lanes}l_{digest.hexdigest()[:12]}.net.xml"
    if not target.is_file():
        with atomic_target(target, suffix=".net.xml") as tmp:
            done = subprocess.run(
                [
                    str(sumo_binary("netconvert")),
                    "--node-files",
                    str(PLAIN_XML[0]),
                    "--edge-files",
                    str(PLAIN_XML[1]),
                    *options,
                    "--output-file",
                    str(tmp),
                ],
                capture_output=True,
                text=True,
                env=sumo_environment(),
                timeout=300,
            )
            if done.returncode != 0:
                raise SumoStartError(f"netconvert failed: {done.stderr.strip()}")
    return target


def _check_well_formed(path: Path) -> None:
    # SUMO 1.28 crashes (SIGSEGV) on XML that is not well-formed, so parse it ourselves first.
    try:
        ElementTree.parse(path)
    except ElementTree.ParseError as error:
        raise SumoStartError(
            f"{path}: not well-formed XML ({error}); SUMO cannot load it"
        ) from None
    except OSError as error:
        raise SumoStartError(f"{path}: cannot read it ({error.strerror})") from None


_checked: set[tuple[str, ...]] = set()


def preflight(arguments: list[str], files: list[Path]) -> None:
    """Load SUMO's inputs once with the sumo binary, in a subprocess with a timeout.

    libsumo runs SUMO inside this process, where a bad input can crash or hang it; the binary
    fails cleanly with SUMO's own message, which this raises as a SumoStartError.
    """
    # keyed by content: a simulation writes its additional file into a fresh temporary
    # folder each start, and the same inputs need no second check
    contents = {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in files if p.exists()}
    key = tuple(contents.get(a, a) for a in arguments)
    if key in _checked:
        return
    for path in files:
        _check_well_formed(path)
    try:
        done = subprocess.run(
            [str(sumo_binary("sumo")), *arguments, "--end", "0", "--no-step-log"],
            capture_output=True,
            text=True,
            env=sumo_environment(),
            timeout=120,
        )
    except subprocess.TimeoutExpired:
        raise SumoStartError("SUMO did not finish loading its inputs within 120 s") from None
    if done.returncode != 0:
        message = (
            "\n".join(line for line in (done.stderr + done.stdout).splitlines() if line.strip())
            or f"exit status {done.returncode}"
        )
        raise SumoStartError(f"SUMO failed to start: {message}")
    _checked.add(key)
