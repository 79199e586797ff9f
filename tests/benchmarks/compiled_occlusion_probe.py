"""How much compiling the per-frame perception would buy: the one-frame occlusion in numba.

    pip install --target /tmp/numba-probe numba==0.61.2 llvmlite==0.44.0
    PYTHONPATH=/tmp/numba-probe .venv/bin/python tests/benchmarks/compiled_occlusion_probe.py

A feasibility probe for the throughput target (docs/performance.md), not a code path:
numba is not one of EneAD's dependencies (adding one is the owner's decision). It records
the occlusion inputs of every frame the throughput benchmark's env produces (BEVFusion-e
on every frame, medium density, random policy), checks that the compiled loop gives
``enead.world.geometry.occlusion``'s shares, and times both on the same frames.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time

import numpy as np

try:
    import numba
except ImportError:
    sys.exit(
        "this probe needs numba, which EneAD does not depend on: install it outside the venv "
        "(the command in this file's docstring) and put it on PYTHONPATH"
    )

from throughput_env import drive_randomly, throughput_env  # this folder (a script)

import enead.world.clip as clip
from enead.world.geometry import occlusion

CORNER_SIGNS = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]])


@numba.njit
def occlusion_one_frame(centre, yaw, size_lwh, sensor_height_m, rays):
    """The same 2.5-D ray sweep as geometry.occlusion, one frame, as plain loops."""
    n = centre.shape[0]
    corner_bearing = np.empty((n, 4))
    near, bearing, distance = np.empty(n), np.empty(n), np.empty(n)
    for b in range(n):
        cos, sin = math.cos(yaw[b]), math.sin(yaw[b])
        bearing[b] = math.atan2(centre[b, 1], centre[b, 0])
        distance[b] = math.hypot(centre[b, 0], centre[b, 1])
        near[b] = np.inf
        for k in range(4):
            lx = CORNER_SIGNS[k, 0] * size_lwh[b, 0] / 2.0
            ly = CORNER_SIGNS[k, 1] * size_lwh[b, 1] / 2.0
            x, y = centre[b, 0] + lx * cos - ly * sin, centre[b, 1] + lx * sin + ly * cos
            corner_bearing[b, k] = math.atan2(y, x)
            near[b] = min(near[b], math.sqrt(x * x + y * y))
    share = np.zeros(n)
    for t in range(n):
        low, high = np.inf, -np.inf
        for k in range(4):
            relative = (corner_bearing[t, k] - bearing[t] + math.pi) % (2.0 * math.pi) - math.pi
            low, high = min(low, relative), max(high, relative)
        total = 0.0
        for ray in range(rays):
            offset = low + (high - low) * ((ray + 0.5) / rays)
            worst = 0.0
            for o in range(n):
                if o == t or not distance[o] < distance[t]:
                    continue
                o_low, o_high = np.inf, -np.inf
                for k in range(4):
                    relative = (corner_bearing[o, k] - bearing[t] + math.pi) % (
                        2.0 * math.pi
                    ) - math.pi
                    o_low, o_high = min(o_low, relative), max(o_high, relative)
                if o_high - o_low > math.pi or offset < o_low or offset > o_high:
                    continue
                shadow = sensor_height_m + (size_lwh[o, 2] - sensor_height_m) * (
                    distance[t] / max(near[o], 1e-3)
                )
                worst = max(worst, min(max(shadow / max(size_lwh[t, 2], 1e-3), 0.0), 1.0))
            total += worst
        share[t] = total / rays
    return share


def numpy_one_frame(centre, yaw, size_lwh, sensor_height_m, rays):
    valid = np.ones((1, len(centre)), dtype=bool)
    return occlusion(centre[None], yaw[None], size_lwh[None], valid, sensor_height_m, rays)[0]


def recorded_frames(steps: int) -> list[tuple]:
    frames = []

    def record(centre, yaw, size_lwh, valid, sensor_height_m, rays):
        frames.append((centre[0].copy(), yaw[0].copy(), size_lwh[0].copy(), sensor_height_m, rays))
        return occlusion(centre, yaw, size_lwh, valid, sensor_height_m, rays)

    clip.occlusion = record  # the closed loop's one-frame snapshots call it per frame
    env = throughput_env("emulated", 1.0, tempfile.mkdtemp())
    drive_randomly(env, steps, np.random.default_rng(0))
    env.close()
    clip.occlusion = occlusion
    return frames


def main(steps: int = 500) -> None:
    frames = recorded_frames(steps)
    boxes = [len(frame[0]) for frame in frames]
    print(f"{len(frames)} frames, boxes per frame: median {np.median(boxes):g}, max {max(boxes)}")
    occlusion_one_frame(*frames[0])  # compile outside the timing
    difference = max(
        float(np.abs(numpy_one_frame(*frame) - occlusion_one_frame(*frame)).max(initial=0.0))
        for frame in frames
    )
    print(f"largest difference between the two: {difference:.1e}")
    for name, function in (("numpy", numpy_one_frame), ("numba", occlusion_one_frame)):
        best = math.inf
        for _ in range(3):
            start = time.perf_counter()
            for frame in frames:
                function(*frame)
            best = min(best, time.perf_counter() - start)
        print(f"{name}: {1000 * best / len(frames):.4f} ms per frame (best of 3)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 500)
