"""The devkit's greedy centre-distance matching as compiled loops (enead.perception.nds).

nuscenes-devkit's ``accumulate`` takes the detections by score, descending (ties: the later
row first, as its ``sorted()[::-1]``), and gives each the nearest ground-truth box of its
frame not taken yet, if nearer than the threshold (the first of equal minima: its strict
``<``). Frames never compete, so the detections are taken in one global order here.

Each detection's candidates are the ground-truth boxes of its frame: a flat array of pairs,
one segment per detection (no padding to the busiest frame). A pair's distance is
``sqrt(dx*dx + dy*dy)``, which can round one ulp apart from the devkit's
``np.linalg.norm`` of the 2-vector: :func:`near_pairs` flags every pair where that ulp could
change a match (within a few ulps of a threshold, or of a rival candidate of the same
detection), and the caller recomputes those with ``np.linalg.norm`` itself.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

# how close (relative) a distance must be to a threshold or to a rival to be recomputed: a
# few ulps (one ulp of a double is at most 2.2e-16 of the value)
NEAR = 1e-15


@numba.njit(cache=True)
def pair_distances(
    det_xy: NDArray, det_frame: NDArray, gt_xy: NDArray, gt_start: NDArray, gt_count: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    """Per detection (in processing order) its distance to each ground-truth row of its
    frame, ``sqrt(dx*dx + dy*dy)``: (distance per pair, the pair's ground-truth row, each
    detection's first pair). Ground-truth rows are in frame order, so a frame's rows are
    ``gt_start[f] .. gt_start[f] + gt_count[f]``."""
    detections = len(det_frame)
    first = np.zeros(detections + 1, dtype=np.int64)
    for i in range(detections):
        first[i + 1] = first[i] + gt_count[det_frame[i]]
    distance = np.empty(first[-1])
    pair_gt = np.empty(first[-1], dtype=np.int64)
    for i in range(detections):
        start = gt_start[det_frame[i]]
        for k in range(first[i + 1] - first[i]):
            g = start + k
            dx = det_xy[i, 0] - gt_xy[g, 0]
            dy = det_xy[i, 1] - gt_xy[g, 1]
            distance[first[i] + k] = np.sqrt(dx * dx + dy * dy)
            pair_gt[first[i] + k] = g
    return distance, pair_gt, first


@numba.njit(cache=True)
def near_pairs(distance: NDArray, first: NDArray, thresholds: NDArray) -> NDArray:
    """The pairs whose distance one ulp could move across a threshold or past a rival: all
    pairs within NEAR (relative) of a threshold, and every pair of a detection whose
    candidates, sorted, have two neighbours within NEAR of each other."""
    near = np.zeros(len(distance), dtype=np.bool_)
    for p in range(len(distance)):
        tolerance = NEAR * distance[p] + 1e-300
        for t in thresholds:
            if abs(distance[p] - t) <= tolerance:
                near[p] = True
    widest = 0
    for i in range(len(first) - 1):
        widest = max(widest, first[i + 1] - first[i])
    ranked = np.empty(widest)
    for i in range(len(first) - 1):
        a, b = first[i], first[i + 1]
        for k in range(b - a):  # insertion sort into the scratch buffer: no allocation
            value, j = distance[a + k], k
            while j > 0 and ranked[j - 1] > value:
                ranked[j] = ranked[j - 1]
                j -= 1
            ranked[j] = value
        for k in range(1, b - a):
            if ranked[k] - ranked[k - 1] <= NEAR * ranked[k]:
                near[a:b] = True
                break
    return near


@numba.njit(cache=True)
def greedy_match(
    distance: NDArray, pair_gt: NDArray, first: NDArray, gt_rows: int, threshold: float
) -> tuple[NDArray, NDArray]:
    """(matched, matched ground-truth row or -1) per detection, in processing order."""
    detections = len(first) - 1
    matched = np.zeros(detections, dtype=np.bool_)
    gt_index = np.full(detections, -1, dtype=np.int64)
    free = np.ones(gt_rows, dtype=np.bool_)
    for i in range(detections):
        best, best_distance = -1, np.inf
        for p in range(first[i], first[i + 1]):
            g = pair_gt[p]
            if free[g] and distance[p] < best_distance:
                best, best_distance = g, distance[p]
        if best >= 0 and best_distance < threshold:
            matched[i] = True
            gt_index[i] = best
            free[best] = False
    return matched, gt_index
