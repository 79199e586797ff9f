"""EneAD's vectorised nuScenes metrics against nuscenes-devkit's own algorithm."""

from __future__ import annotations

import numpy as np
import pytest

from enead.perception.nds import TP_METRICS, Boxes, devkit_metrics, vehicle_metrics


def random_case(seed: int, frames: int = 40, tie_scores: bool = False):
    rng = np.random.default_rng(seed)
    gt_rows, det_rows = [], []
    for frame in range(frames):
        for _ in range(rng.integers(0, 9)):
            xy = rng.uniform(-60, 60, 2)
            cls = rng.choice(3, p=[0.7, 0.2, 0.1])
            row = (
                frame,
                [*xy, 1.0],
                rng.uniform(1.5, 12.0, 3),
                rng.uniform(-np.pi, np.pi),
                rng.normal(0, 10, 2),
                cls,
                rng.integers(0, 3),
            )
            gt_rows.append(row)
            if rng.random() < 0.8:  # detected, with errors
                f, t, s, y, v, c, a = row
                t = np.asarray(t) + [*rng.normal(0, 0.8, 2), 0]
                s = np.asarray(s) * rng.lognormal(0, 0.1, 3)
                y = y + rng.normal(0, 0.3) + (np.pi if rng.random() < 0.05 else 0.0)
                v = np.asarray(v) + rng.normal(0, 1.0, 2)
                a = a if rng.random() < 0.8 else rng.integers(1, 4)
                det_rows.append((f, t, s, y, v, c, a, rng.uniform(0.2, 1.0)))
        for _ in range(rng.poisson(2)):  # false positives
            det_rows.append(
                (
                    frame,
                    [*rng.uniform(-55, 55, 2), 1.0],
                    rng.uniform(1.5, 5, 3),
                    rng.uniform(-3, 3),
                    rng.normal(0, 5, 2),
                    rng.integers(0, 3),
                    rng.integers(1, 4),
                    rng.uniform(0.0, 0.6),
                )
            )
    order = rng.permutation(len(det_rows))
    det_rows = [det_rows[i] for i in order]

    def boxes(rows, scores):
        return Boxes(
            frame=np.array([r[0] for r in rows], dtype=int),
            translation=np.array([r[1] for r in rows], dtype=float).reshape(-1, 3),
            size_wlh=np.array([r[2] for r in rows], dtype=float).reshape(-1, 3),
            yaw=np.array([r[3] for r in rows], dtype=float),
            velocity=np.array([r[4] for r in rows], dtype=float).reshape(-1, 2),
            class_id=np.array([r[5] for r in rows], dtype=int),
            attribute=np.array([r[6] for r in rows], dtype=int),
            score=scores,
        )

    scores = np.array([r[7] for r in det_rows])
    if tie_scores:
        scores = np.round(scores, 1)  # many exact ties: the devkit's tie-breaking matters
    return boxes(gt_rows, None), boxes(det_rows, scores), frames


def assert_same(ours, theirs):
    assert set(ours.per_class) == set(theirs.per_class)
    for name, metrics in theirs.per_class.items():
        for threshold, ap in metrics.ap.items():
            assert ours.per_class[name].ap[threshold] == pytest.approx(ap, abs=1e-9)
        for metric in TP_METRICS:
            assert ours.per_class[name].tp_errors[metric] == pytest.approx(
                metrics.tp_errors[metric], abs=1e-9, nan_ok=True
            )
    assert ours.nds == pytest.approx(theirs.nds, abs=1e-9)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("ties", [False, True], ids=["distinct", "tied_scores"])
def test_matches_the_devkit_on_random_cases(seed, ties):
    gt, det, frames = random_case(seed, tie_scores=ties)
    assert_same(vehicle_metrics(gt, det, frames), devkit_metrics(gt, det, frames))


def test_perfect_detections_score_one_and_no_detections_zero():
    gt, _, frames = random_case(3)
    perfect = Boxes(
        gt.frame,
        gt.translation,
        gt.size_wlh,
        gt.yaw,
        gt.velocity,
        gt.class_id,
        gt.attribute,
        np.linspace(1.0, 0.5, len(gt)),
    )
    ours, theirs = vehicle_metrics(gt, perfect, frames), devkit_metrics(gt, perfect, frames)
    assert_same(ours, theirs)
    assert ours.mean_ap == pytest.approx(1.0) and ours.tp_errors["trans_err"] == 0.0
    assert ours.nds == pytest.approx(1.0)
    empty = perfect.select(np.zeros(len(perfect), dtype=bool))
    assert_same(vehicle_metrics(gt, empty, frames), devkit_metrics(gt, empty, frames))
    assert vehicle_metrics(gt, empty, frames).nds == 0.0


def test_only_classes_present_in_the_ground_truth_count():
    gt, det, frames = random_case(5)
    cars = gt.select(gt.class_id == 0)
    result = vehicle_metrics(cars, det, frames)
    assert list(result.per_class) == ["car"]
    assert_same(result, devkit_metrics(cars, det, frames))


def test_bad_boxes_are_named():
    with pytest.raises(ValueError, match="translation row 1 is not finite"):
        Boxes(
            np.array([0, 0]),
            np.array([[0.0, 0, 0], [np.nan, 0, 0]]),
            np.ones((2, 3)),
            np.zeros(2),
            np.zeros((2, 2)),
            np.zeros(2, int),
            np.zeros(2, int),
        )
    with pytest.raises(ValueError, match="size_wlh row 0 .* must be > 0"):
        Boxes(
            np.array([0]),
            np.zeros((1, 3)),
            np.array([[0.0, 1, 1]]),
            np.zeros(1),
            np.zeros((1, 2)),
            np.zeros(1, int),
            np.zeros(1, int),
        )


ORIGIN = np.array([613.27, 1641.93])  # a global frame: the ego far from (0, 0)


def global_boxes(xy, frame=None, score=None):
    n = len(xy)
    return Boxes(
        np.zeros(n, dtype=int) if frame is None else frame,
        np.column_stack([xy, np.ones(n)]),
        np.full((n, 3), 2.0),
        np.zeros(n),
        np.zeros((n, 2)),
        np.zeros(n, dtype=int),
        np.ones(n, dtype=int),
        score,
    )


def test_the_range_filter_is_the_devkits_ego_dist_on_the_circle():
    """Boxes placed on the 50 m circle around an ego pose in a global frame: the filter keeps
    exactly the boxes the devkit's DetectionBox.ego_dist keeps; np.hypot (the filter before
    2026-12-18) keeps others, so the case can tell them apart."""
    from enead.perception.nds import to_eval_boxes

    angle = np.random.default_rng(0).uniform(-np.pi, np.pi, 400)
    xy = ORIGIN + 50.0 * np.column_stack([np.cos(angle), np.sin(angle)])
    boxes = global_boxes(xy)
    origin = ORIGIN[None, :]
    kept = boxes.in_range(origin)
    devkit = [b.ego_dist < 50.0 for b in to_eval_boxes(boxes, 1, False, origin).all]
    assert len(kept) == sum(devkit) and 0 < len(kept) < len(boxes)
    offset = xy - ORIGIN
    assert (np.hypot(offset[:, 0], offset[:, 1]) < 50.0).sum() != sum(devkit)


def _distances(a, b):
    """(sqrt(dx*dx + dy*dy), the devkit's np.linalg.norm of each 2-vector) between rows."""
    d = a - b
    return np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]), np.array([np.linalg.norm(v) for v in d])


def _decisive(rng, draw, wanted: int, batch: int = 50_000):
    """Rows of ``draw(rng, batch)`` where its decision differs by formula (about 1 in 10^4)."""
    found = []
    for _ in range(20):
        rows, split = draw(rng, batch)
        found += [tuple(r[i] for r in rows) for i in np.flatnonzero(split)]
        if len(found) >= wanted:
            return found[:wanted]
    if not found:  # the two formulas round alike on this CPU's BLAS (an AMD EPYC's does)
        pytest.skip(
            f"np.linalg.norm and sqrt(dx*dx + dy*dy) agreed on all {20 * batch} draws here: "
            "no case on this CPU tells the two formulas apart"
        )
    raise AssertionError(f"{len(found)} decisive cases drawn, {wanted} wanted")


def _on_threshold(threshold):
    def draw(rng, n):
        gt = ORIGIN + rng.uniform(-30, 30, (n, 2))
        angle = rng.uniform(-np.pi, np.pi, n)
        det = gt + threshold * np.column_stack([np.cos(angle), np.sin(angle)])
        plain, norm = _distances(det, gt)
        return (gt, det), (plain < threshold) != (norm < threshold)

    return draw


def _between_two(rng, n):
    det = ORIGIN + rng.uniform(-30, 30, (n, 2))
    a, b = (
        det + 1.3 * np.column_stack([np.cos(t), np.sin(t)])
        for t in rng.uniform(-np.pi, np.pi, (2, n))
    )
    (plain_a, norm_a), (plain_b, norm_b) = _distances(det, a), _distances(det, b)
    return (det, a, b), (plain_a < plain_b) != (norm_a < norm_b)


def test_matches_at_the_thresholds_and_ties_are_the_devkits():
    """Detections a threshold away from their ground truth where np.linalg.norm (the devkit's
    center_distance) and sqrt(dx*dx + dy*dy) fall on opposite sides of it, and detections
    between two ground-truth boxes that the two formulas rank apart, in a global frame (drawn
    until decisive; one case per frame): the metrics equal the devkit's."""
    rng = np.random.default_rng(1)
    cases = [
        ("threshold", c) for t in (0.5, 1.0, 2.0, 4.0) for c in _decisive(rng, _on_threshold(t), 2)
    ]
    cases += [("rivals", c) for c in _decisive(rng, _between_two, 8)]
    gt_xy, det_xy, gt_frame, gt_size = [], [], [], []
    for frame, (kind, case) in enumerate(cases):
        if kind == "threshold":
            gt_xy.append(case[0])
            det_xy.append(case[1])
            gt_frame.append(frame)
            gt_size.append(2.0)
        else:  # the rivals differ in size, so which one matched shows in the scale error
            det_xy.append(case[0])
            gt_xy += [case[1], case[2]]
            gt_frame += [frame, frame]
            gt_size += [2.0, 3.0]
    frames = len(cases)
    gt = global_boxes(np.array(gt_xy), np.array(gt_frame))
    gt.size_wlh[:] = np.array(gt_size)[:, None]
    det = global_boxes(np.array(det_xy), np.arange(frames), rng.uniform(0.2, 1.0, frames))
    origin = np.repeat(ORIGIN[None, :], frames, axis=0)
    assert_same(vehicle_metrics(gt, det, frames, origin), devkit_metrics(gt, det, frames, origin))
