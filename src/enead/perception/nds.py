"""nuScenes detection metrics (NDS, mAP, TP errors) by nuscenes-devkit's algorithm.

Two implementations of the same numbers:

- :func:`devkit_metrics` builds the devkit's own ``EvalBoxes`` of ``DetectionBox`` and calls
  its ``accumulate`` / ``calc_ap`` / ``calc_tp`` (nuscenes-devkit 1.2.0,
  nuscenes/eval/detection/algo.py). It is the reference.
- :func:`vehicle_metrics` reimplements that algorithm with numpy, vectorised across frames
  (the greedy matching a compiled loop over each detection's candidates in its frame,
  enead.perception.nds_matching), and returns the devkit's numbers to 1e-9
  (tests/test_nds.py compares them on randomised cases).

The world has vehicles only, while the devkit averages over its 10 classes; EneAD reports the
mean over the vehicle classes present in the ground truth: "vehicle NDS". Settings are the
devkit's detection_cvpr_2019: class range 50 m (car, truck, bus), centre-distance thresholds
0.5 / 1 / 2 / 4 m, TP errors at 2 m, min recall and precision 0.1, mAP weight 5.

Boxes are in the ego frame, so a box's distance from the ego is the norm of its (x, y); or
in a global frame with the ego's position per frame given (``origin_xy``, as the results-file
backend keeps nuScenes' own coordinates). Both comparisons that decide which box counts are
made with the devkit's own float operations: the 50 m filter as its ``ego_dist`` (the square
root of the summed squares of the offset from the ego pose), and a match distance as its
``center_distance`` (``np.linalg.norm`` of the 2-vector, a dot product that can round apart
from ``sqrt(dx*dx + dy*dy)`` by one ulp) wherever one ulp could change the match: within a
few ulps of a threshold or of a rival's distance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from enead.perception.nds_matching import greedy_match, near_pairs, pair_distances

VEHICLE_CLASSES = ("car", "truck", "bus")  # enead.world's class indices 0, 1, 2
ATTRIBUTES = ("", "vehicle.moving", "vehicle.stopped", "vehicle.parked")  # 0 = no attribute
TP_METRICS = ("trans_err", "scale_err", "orient_err", "vel_err", "attr_err")
DIST_THRESHOLDS = (0.5, 1.0, 2.0, 4.0)
DIST_TH_TP = 2.0
CLASS_RANGE_M = 50.0
MIN_RECALL = 0.1
MIN_PRECISION = 0.1
MEAN_AP_WEIGHT = 5
N_RECALL = 101  # the devkit's DetectionMetricData.nelem


BOX_FIELDS = (
    "frame",
    "translation",
    "size_wlh",
    "yaw",
    "velocity",
    "class_id",
    "attribute",
    "score",
)


@dataclass
class Boxes:
    """Boxes of many frames ("samples"), in the ego frame; one row per box.

    Rows are kept in (frame, then given) order, the order in which the devkit lists boxes
    (it breaks score ties by that order).
    """

    frame: NDArray  # (N,) int
    translation: NDArray  # (N, 3)
    size_wlh: NDArray  # (N, 3), all > 0
    yaw: NDArray  # (N,)
    velocity: NDArray  # (N, 2)
    class_id: NDArray  # (N,) index into VEHICLE_CLASSES
    attribute: NDArray  # (N,) index into ATTRIBUTES
    score: NDArray = field(default=None)  # (N,) detections only

    def __post_init__(self) -> None:
        n = len(self.frame)
        if self.score is None:
            self.score = np.full(n, -1.0)
        for name in BOX_FIELDS[1:]:
            value = np.asarray(getattr(self, name))
            if value.shape[0] != n:
                raise ValueError(f"Boxes.{name} has {value.shape[0]} rows, frame has {n}")
            # a velocity may be NaN: nuScenes does not know every one (its error is skipped)
            bad = np.isinf(value) if name == "velocity" else ~np.isfinite(value)
            if value.dtype.kind == "f" and bad.any():
                row = int(np.flatnonzero(bad.reshape(n, -1).any(axis=1))[0])
                raise ValueError(f"Boxes.{name} row {row} is not finite: {value[row]}")
            setattr(self, name, value)
        if n and (self.size_wlh <= 0.0).any():
            row = int(np.flatnonzero((self.size_wlh <= 0.0).any(axis=1))[0])
            raise ValueError(f"Boxes.size_wlh row {row} is {self.size_wlh[row]}: sizes must be > 0")
        frame = np.asarray(self.frame)
        if n > 1 and (frame[1:] < frame[:-1]).any():  # a stable sort leaves ordered rows
            order = np.argsort(frame, kind="stable")
            for name in BOX_FIELDS:
                setattr(self, name, getattr(self, name)[order])

    def __len__(self) -> int:
        return len(self.frame)

    @classmethod
    def trusted(cls, **fields: NDArray) -> Boxes:
        """Boxes derived from valid ones (rows selected, moved by finite amounts), frames in
        order: the checks of the constructor are skipped, because the closed loop builds
        tens of these per frame and the checks cost more than the arithmetic."""
        boxes = object.__new__(cls)
        for name in BOX_FIELDS:
            setattr(boxes, name, fields[name])
        return boxes

    @classmethod
    def concat(cls, parts: list[Boxes], frame_offsets: list[int] | None = None) -> Boxes:
        """The rows of ``parts`` in order, each part's frames shifted by its offset."""
        offsets = frame_offsets or [0] * len(parts)
        frame = np.concatenate([p.frame + o for p, o in zip(parts, offsets, strict=True)])
        fields = {f: np.concatenate([getattr(p, f) for p in parts]) for f in BOX_FIELDS[1:]}
        if np.all(frame[1:] >= frame[:-1]):  # already in frame order: nothing to check
            return cls.trusted(frame=frame, **fields)
        return cls(frame, **fields)

    def select(self, mask: NDArray) -> Boxes:
        return Boxes.trusted(**{name: getattr(self, name)[mask] for name in BOX_FIELDS})

    def in_range(self, origin_xy: NDArray | None = None) -> Boxes:
        """The devkit's class-range filter: distance from the ego below 50 m, computed as its
        ``DetectionBox.ego_dist`` (sqrt of the summed squares of the offset from the ego;
        np.hypot rounds differently on the circle). ``origin_xy``: the ego's (x, y) per frame
        when the boxes are in a global frame; None for boxes in the ego frame."""
        return self.select(self.in_range_mask(origin_xy))

    def in_range_mask(self, origin_xy: NDArray | None = None) -> NDArray:
        """The rows :meth:`in_range` keeps."""
        dx, dy = self.translation[:, 0], self.translation[:, 1]
        if origin_xy is not None:
            dx, dy = dx - origin_xy[self.frame, 0], dy - origin_xy[self.frame, 1]
        return np.sqrt(dx**2 + dy**2) < CLASS_RANGE_M


def concat_frames(boxes: list[Boxes], frames: list[int]) -> tuple[Boxes, int]:
    """Boxes of several sequences as one set of frames (sequence k's follow k-1's)."""
    offsets = np.concatenate([[0], np.cumsum(frames)[:-1]]).astype(int).tolist()
    return Boxes.concat(boxes, offsets), int(sum(frames))


@dataclass
class ClassMetrics:
    ap: dict[float, float]  # per distance threshold
    tp_errors: dict[str, float]

    @property
    def mean_ap(self) -> float:
        return float(np.mean(list(self.ap.values())))


@dataclass
class DetectionMetrics:
    """Vehicle NDS and its parts: means over the vehicle classes present in the GT."""

    per_class: dict[str, ClassMetrics]

    @property
    def mean_ap(self) -> float:
        return float(np.mean([m.mean_ap for m in self.per_class.values()]))

    @property
    def tp_errors(self) -> dict[str, float]:
        return {
            name: float(np.nanmean([m.tp_errors[name] for m in self.per_class.values()]))
            for name in TP_METRICS
        }

    @property
    def nds(self) -> float:
        scores = [max(1.0 - error, 0.0) for error in self.tp_errors.values()]
        return float(MEAN_AP_WEIGHT * self.mean_ap + np.sum(scores)) / float(
            MEAN_AP_WEIGHT + len(scores)
        )

    def summary(self) -> dict[str, float]:
        errors = self.tp_errors
        return {
            "nds": self.nds,
            "map": self.mean_ap,
            "mate": errors["trans_err"],
            "mase": errors["scale_err"],
            "maoe": errors["orient_err"],
            "mave": errors["vel_err"],
            "maae": errors["attr_err"],
        }


# --------------------------------------------------------------------------------------------
# the devkit's own functions (the reference)
# --------------------------------------------------------------------------------------------
def _devkit_in_range(eval_boxes):
    """The distance step of the devkit's filter_eval_boxes (its other steps need a nuScenes
    database: boxes without points, bike racks; neither applies to emulated vehicles)."""
    for token in eval_boxes.sample_tokens:
        eval_boxes.boxes[token] = [b for b in eval_boxes[token] if b.ego_dist < CLASS_RANGE_M]
    return eval_boxes


def to_eval_boxes(boxes: Boxes, frames: int, detections: bool, origin_xy=None):
    """The devkit's EvalBoxes of DetectionBox, one sample per frame ("f<index>"), each box's
    ``ego_translation`` its offset from the ego (``origin_xy`` per frame, or the origin) as
    the devkit's add_center_dist computes it."""
    from nuscenes.eval.common.data_classes import EvalBoxes
    from nuscenes.eval.detection.data_classes import DetectionBox
    from pyquaternion import Quaternion

    eval_boxes = EvalBoxes()
    per_frame: list[list] = [[] for _ in range(frames)]
    for i in range(len(boxes)):
        rotation = Quaternion(axis=[0.0, 0.0, 1.0], angle=float(boxes.yaw[i]))
        per_frame[int(boxes.frame[i])].append(
            DetectionBox(
                sample_token=f"f{int(boxes.frame[i])}",
                translation=tuple(float(v) for v in boxes.translation[i]),
                size=tuple(float(v) for v in boxes.size_wlh[i]),
                rotation=tuple(float(v) for v in rotation.elements),
                velocity=tuple(float(v) for v in boxes.velocity[i]),
                ego_translation=_ego_translation(boxes.translation[i], boxes.frame[i], origin_xy),
                detection_name=VEHICLE_CLASSES[int(boxes.class_id[i])],
                detection_score=float(boxes.score[i]) if detections else -1.0,
                attribute_name=ATTRIBUTES[int(boxes.attribute[i])],
            )
        )
    for frame, frame_boxes in enumerate(per_frame):
        eval_boxes.add_boxes(f"f{frame}", frame_boxes)
    return eval_boxes


def devkit_metrics(
    gt: Boxes, detections: Boxes, frames: int, origin_xy: NDArray | None = None
) -> DetectionMetrics:
    """Vehicle metrics computed by nuscenes-devkit's range filter (its boxes' ``ego_dist``)
    and its accumulate / calc_ap / calc_tp."""
    from nuscenes.eval.common.utils import center_distance
    from nuscenes.eval.detection.algo import accumulate, calc_ap, calc_tp

    gt_boxes = _devkit_in_range(to_eval_boxes(gt, frames, False, origin_xy))
    pred_boxes = _devkit_in_range(to_eval_boxes(detections, frames, True, origin_xy))
    gt = gt.in_range(origin_xy)  # the classes present (the same boxes: tests check it)
    per_class = {}
    for class_id in np.flatnonzero(np.bincount(gt.class_id)):  # np.unique's order, no sort
        name = VEHICLE_CLASSES[int(class_id)]
        ap = {}
        data = {}
        for threshold in DIST_THRESHOLDS:
            data[threshold] = accumulate(gt_boxes, pred_boxes, name, center_distance, threshold)
            ap[threshold] = calc_ap(data[threshold], MIN_RECALL, MIN_PRECISION)
        errors = {m: calc_tp(data[DIST_TH_TP], MIN_RECALL, m) for m in TP_METRICS}
        per_class[name] = ClassMetrics(ap, errors)
    return DetectionMetrics(per_class)


def _ego_translation(translation, frame, origin_xy) -> tuple[float, float, float]:
    if origin_xy is None:
        return tuple(float(v) for v in translation)
    x, y = (float(v) for v in origin_xy[int(frame)])
    return (float(translation[0]) - x, float(translation[1]) - y, float(translation[2]))


# --------------------------------------------------------------------------------------------
# the vectorised reimplementation
# --------------------------------------------------------------------------------------------
def _cummean(x: NDArray) -> NDArray:
    """Cumulative mean that skips NaN; all-NaN gives ones (the devkit's convention)."""
    nan = np.isnan(x)
    if nan.all():
        return np.ones(len(x))
    total = np.nancumsum(x.astype(float))
    count = np.cumsum(~nan)
    return np.divide(total, count, out=np.zeros_like(total), where=count != 0)


@dataclass
class _Matches:
    matched: NDArray  # (P,) bool, detections in the devkit's processing order
    gt_index: NDArray  # (P,) index into the class's GT rows, -1 when unmatched
    score: NDArray  # (P,) in processing order
    order: NDArray  # (P,) detection rows in processing order


class _Matcher:
    """The devkit's greedy matching of one class (enead.perception.nds_matching): detections
    by score, descending, ties by later row first (as the devkit's sorted()[::-1] does), each
    against the ground truth of its frame. Distances do not depend on the threshold and are
    computed once for all four."""

    def __init__(self, gt: Boxes, det: Boxes, frames: int) -> None:
        self.order = np.lexsort((-np.arange(len(det)), -det.score))
        self.score = det.score[self.order]
        gt_count = np.bincount(gt.frame, minlength=frames)
        gt_start = np.concatenate([[0], np.cumsum(gt_count)[:-1]]).astype(np.int64)
        det_xy = np.ascontiguousarray(det.translation[self.order, :2], dtype=np.float64)
        gt_xy = np.ascontiguousarray(gt.translation[:, :2], dtype=np.float64)
        self.distance, self.pair_gt, self.first = pair_distances(
            det_xy, det.frame[self.order].astype(np.int64), gt_xy, gt_start, gt_count
        )
        _devkit_distances(self.distance, self.pair_gt, self.first, det_xy, gt_xy)
        self.gt_rows = len(gt)

    def match(self, threshold: float) -> _Matches:
        matched, gt_index = greedy_match(
            self.distance, self.pair_gt, self.first, self.gt_rows, threshold
        )
        return _Matches(matched, gt_index, self.score, self.order)


def _devkit_distances(
    distance: NDArray, pair_gt: NDArray, first: NDArray, det_xy: NDArray, gt_xy: NDArray
) -> None:
    """Give the candidate pairs' distances the devkit's ``center_distance`` value wherever
    one ulp could change a match (in place; ``first``: each detection's first pair).

    The devkit takes np.linalg.norm of each 2-vector, a dot product that may round apart
    from sqrt(dx*dx + dy*dy) by an ulp. That decides a match only near one of the four
    thresholds (hit or miss) or near another distance of the same detection (which ground
    truth is the nearest): those pairs are recomputed with np.linalg.norm (a few per
    evaluation, so the compiled path keeps its speed)."""
    near = np.flatnonzero(near_pairs(distance, first, np.array(DIST_THRESHOLDS)))
    detection = np.searchsorted(first, near, side="right") - 1
    for p, i in zip(near, detection, strict=True):
        offset = det_xy[i] - gt_xy[pair_gt[p]]
        distance[p] = np.linalg.norm(np.array([offset[0], offset[1]]))


def _interp_errors(matches: _Matches, errors: NDArray, confidence: NDArray) -> NDArray:
    tmp = _cummean(errors)
    match_conf = matches.score[matches.matched]
    return np.interp(confidence[::-1], match_conf[::-1], tmp[::-1])[::-1]


def _class_metrics(gt: Boxes, det: Boxes, frames: int) -> ClassMetrics:
    npos = len(gt)
    ap, tp_errors = {}, None
    matcher = _Matcher(gt, det, frames)
    for threshold in DIST_THRESHOLDS:
        matches = matcher.match(threshold)
        if not matches.matched.any():
            ap[threshold] = 0.0  # the devkit's no_predictions(): zero precision
            if threshold == DIST_TH_TP:
                tp_errors = dict.fromkeys(TP_METRICS, 1.0)
            continue
        tp = np.cumsum(matches.matched).astype(float)
        fp = np.cumsum(~matches.matched).astype(float)
        precision = tp / (fp + tp)
        recall = tp / float(npos)
        recall_interp = np.linspace(0, 1, N_RECALL)
        precision = np.interp(recall_interp, recall, precision, right=0)
        confidence = np.interp(recall_interp, recall, matches.score, right=0)
        clipped = precision[round(100 * MIN_RECALL) + 1 :] - MIN_PRECISION
        clipped[clipped < 0] = 0
        ap[threshold] = float(np.mean(clipped)) / (1.0 - MIN_PRECISION)
        if threshold != DIST_TH_TP:
            continue
        rows = matches.order[matches.matched]
        g = matches.gt_index[matches.matched]
        d_xy = det.translation[rows, :2] - gt.translation[g, :2]
        d_v = det.velocity[rows] - gt.velocity[g]
        wlh_gt, wlh_det = gt.size_wlh[g], det.size_wlh[rows]
        intersection = np.prod(np.minimum(wlh_gt, wlh_det), axis=1)
        union = np.prod(wlh_gt, axis=1) + np.prod(wlh_det, axis=1) - intersection
        period = 2 * np.pi
        diff = (gt.yaw[g] - det.yaw[rows] + period / 2) % period - period / 2
        diff = np.where(diff > np.pi, diff - 2 * np.pi, diff)
        gt_attr = gt.attribute[g]
        attr_err = np.where(gt_attr == 0, np.nan, 1.0 - (gt_attr == det.attribute[rows]))
        raw = {
            "trans_err": np.sqrt(d_xy[:, 0] ** 2 + d_xy[:, 1] ** 2),
            "vel_err": np.sqrt(d_v[:, 0] ** 2 + d_v[:, 1] ** 2),
            "scale_err": 1.0 - intersection / union,
            "orient_err": np.abs(diff),
            "attr_err": attr_err,
        }
        max_recall_ind = int(np.flatnonzero(confidence)[-1]) if np.any(confidence) else 0
        first = round(100 * MIN_RECALL) + 1
        tp_errors = {}
        for name in TP_METRICS:
            curve = _interp_errors(matches, raw[name], confidence)
            tp_errors[name] = (
                1.0 if max_recall_ind < first else float(np.mean(curve[first : max_recall_ind + 1]))
            )
    return ClassMetrics(ap, tp_errors)


def vehicle_metrics(
    gt: Boxes, detections: Boxes, frames: int, origin_xy: NDArray | None = None
) -> DetectionMetrics:
    """Vehicle NDS, mAP and TP errors of ``detections`` against ``gt`` over ``frames``;
    ``origin_xy``: the ego's (x, y) per frame for boxes in a global frame (None: ego frame)."""
    if (
        len(gt)
        and int(gt.frame.max()) >= frames
        or len(detections)
        and int(detections.frame.max()) >= frames
    ):
        raise ValueError(f"a box names a frame >= frames = {frames}")
    gt_kept, det_kept = gt.in_range_mask(origin_xy), detections.in_range_mask(origin_xy)
    if not gt_kept.any():
        raise ValueError("no ground-truth box within 50 m: NDS is undefined")
    per_class = {}
    # the classes in range, in np.unique's order; each class's boxes gathered once
    for class_id in np.flatnonzero(np.bincount(gt.class_id[gt_kept])):
        class_gt = gt.select(gt_kept & (gt.class_id == class_id))
        class_det = detections.select(det_kept & (detections.class_id == class_id))
        per_class[VEHICLE_CLASSES[int(class_id)]] = _class_metrics(class_gt, class_det, frames)
    return DetectionMetrics(per_class)
