"""What ObjectTracker.update costs per frame on the benchmark env's own detections.

    PYTHONPATH=<tree>/src .venv/bin/python tests/benchmarks/tracker_cost.py [steps]

Drives the throughput benchmark's env (throughput_env.py: emulated, tracked, random policy)
for ``steps`` decision steps, recording every frame the tracker is given, then replays
those frames through a fresh tracker five times and prints the best time per frame. Under
PYTHONPATH=<another tree>/src it times that tree's tracker on its own frames (the same
frames when both trees drive alike).
"""

from __future__ import annotations

import sys
import tempfile
import time

import numpy as np
from throughput_env import drive_randomly, throughput_env  # this folder (a script)

import enead.perception.tracking as tracking


def main(steps: int = 3000) -> None:
    frames = []
    update = tracking.ObjectTracker.update

    def recorded(self, detections, time_s, ego_xy, heading_rad):
        frames.append((detections, time_s, np.array(ego_xy), heading_rad))
        return update(self, detections, time_s, ego_xy, heading_rad)

    tracking.ObjectTracker.update = recorded
    env = throughput_env("emulated", 1.0, tempfile.mkdtemp())
    drive_randomly(env, steps, np.random.default_rng(0))
    env.close()
    tracking.ObjectTracker.update = update
    best = float("inf")
    for _ in range(6):  # the first replay compiles nothing (the env did) but warms caches
        tracker = tracking.ObjectTracker(tracking.TrackingSettings())
        started = time.perf_counter()
        for detections, time_s, ego_xy, heading_rad in frames:
            tracker.update(detections, time_s, ego_xy, heading_rad)
        best = min(best, time.perf_counter() - started)
    print(f"{len(frames)} frames: {1e6 * best / len(frames):.1f} us per frame (best of 6)")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
