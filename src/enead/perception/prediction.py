"""The ``prediction`` interpolation knob: tracks, and a small learned trajectory predictor.

Skipped frames are filled from the last key frame. ``linear`` moves each detection at its own
(noisy) velocity estimate; ``prediction`` associates detections over key frames into tracks
(mutual nearest neighbours on centre distance, gated, after constant-velocity propagation) and
predicts the next 1-9 frames from a track's last positions with a small neural network,
trained on SUMO's tracks with detector-like noise (``python -m enead.train
+experiment=predictor``). Its FLOPs per predicted object, measured by torch's flop counter,
count in the configuration's cost.

Features, in the frame of the track's last observed heading: the last ``HISTORY`` observed
positions relative to the newest, over the observation spacing (a velocity-like scale), the
detector's velocity estimate, and the spacing itself. Output: displacements at horizons
1..``HORIZON`` frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray

from enead.perception.nds import Boxes
from enead.perception.tracking import mutual_nearest, to_global
from enead.world.clip import Clip

HISTORY = 4  # observed positions per track fed to the model
HORIZON = 9  # frames predicted (the knob skips up to 9)
MAX_SPACING = 10  # frames between observations (skip + 1)
FEATURES = 2 * (HISTORY - 1) + 2 + 1


class TrajectoryNet(torch.nn.Module):
    """MLP: features -> displacements (x, y) at horizons 1..HORIZON, in metres."""

    def __init__(self, hidden: int = 64) -> None:
        super().__init__()
        self.net = torch.nn.Sequential(
            torch.nn.Linear(FEATURES, hidden),
            torch.nn.ReLU(),
            torch.nn.Linear(hidden, hidden),
            torch.nn.ReLU(),
            torch.nn.Linear(hidden, 2 * HORIZON),
        )

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.net(features).view(-1, HORIZON, 2)


def _rotation(heading: NDArray) -> NDArray:
    cos, sin = np.cos(heading), np.sin(heading)
    return np.stack([np.stack([cos, sin], -1), np.stack([-sin, cos], -1)], -2)  # global->local


def features(
    history_xy: NDArray, velocity: NDArray, spacing: NDArray, step_s: float
) -> tuple[NDArray, NDArray]:
    """(features, rotation) for tracks.

    history_xy (n, HISTORY, 2) global positions, oldest first; velocity (n, 2) the detector's
    estimate (global axes); spacing (n,) frames between observations.
    """
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    track_dir = history_xy[:, -1] - history_xy[:, 0]
    heading = np.where(
        speed > 0.5,
        np.arctan2(velocity[:, 1], velocity[:, 0]),
        np.arctan2(track_dir[:, 1], track_dir[:, 0]),
    )
    rotation = _rotation(heading)
    relative = history_xy[:, :-1] - history_xy[:, -1:]  # (n, H-1, 2)
    local = np.einsum("nij,nkj->nki", rotation, relative)
    scale = (spacing * step_s)[:, None, None]
    v_local = np.einsum("nij,nj->ni", rotation, velocity)
    feats = np.concatenate(
        [(local / scale).reshape(len(local), -1), v_local, (spacing / MAX_SPACING)[:, None]], axis=1
    )
    return feats.astype(np.float32), rotation


@dataclass
class TrackSet:
    """Ground-truth tracks of clips: global positions and velocities at 20 Hz."""

    xy: list[NDArray]  # per track (T, 2)
    velocity: list[NDArray]  # per track (T, 2), global axes


def clip_tracks(clip: Clip, min_length: int = HISTORY * MAX_SPACING + HORIZON) -> TrackSet:
    """Each vehicle's contiguous run of frames in the clip, in global coordinates."""
    frame = np.repeat(np.arange(clip.frames), np.diff(clip.frame_box_start))
    heading = clip.ego_heading_rad[frame]
    cos, sin = np.cos(heading), np.sin(heading)
    x, y = clip.box_center[:, 0], clip.box_center[:, 1]
    gx = clip.ego_xy[frame, 0] + cos * x - sin * y
    gy = clip.ego_xy[frame, 1] + sin * x + cos * y
    vx = cos * clip.box_velocity[:, 0] - sin * clip.box_velocity[:, 1]
    vy = sin * clip.box_velocity[:, 0] + cos * clip.box_velocity[:, 1]
    xy, velocity = [], []
    order = np.lexsort((frame, clip.box_track))
    track, frame_sorted = clip.box_track[order], frame[order]
    breaks = np.flatnonzero((np.diff(track) != 0) | (np.diff(frame_sorted) != 1)) + 1
    for run in np.split(np.arange(len(order)), breaks):
        if len(run) >= min_length:
            rows = order[run]
            xy.append(np.column_stack([gx[rows], gy[rows]]))
            velocity.append(np.column_stack([vx[rows], vy[rows]]))
    return TrackSet(xy, velocity)


@dataclass
class NoiseModel:
    """Detector-like observation noise for training and evaluation (ranges, drawn per sample)."""

    position_m: tuple[float, float] = (0.05, 0.6)
    velocity_mps: tuple[float, float] = (0.1, 0.8)


DETECTOR_NOISE = NoiseModel()


def samples(
    tracks: TrackSet,
    count: int,
    rng: np.random.Generator,
    step_s: float,
    noise: NoiseModel = DETECTOR_NOISE,
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """(features, target displacements (local), rotation, constant-velocity displacements)."""
    lengths = np.array([len(t) for t in tracks.xy])
    if len(lengths) == 0:
        raise ValueError("no track is long enough to make training samples")
    which = rng.choice(len(lengths), count, p=lengths / lengths.sum())
    spacing = rng.integers(1, MAX_SPACING + 1, count)
    history, velocity, future = [], [], []
    for k, s in zip(which, spacing, strict=True):
        xy, v = tracks.xy[k], tracks.velocity[k]
        first = (HISTORY - 1) * s
        t = int(rng.integers(first, len(xy) - HORIZON))
        history.append(xy[t - first : t + 1 : s])
        velocity.append(v[t])
        future.append(xy[t + 1 : t + 1 + HORIZON] - xy[t])
    history, velocity, future = map(np.asarray, (history, velocity, future))
    sigma_p = rng.uniform(*noise.position_m, count)
    sigma_v = rng.uniform(*noise.velocity_mps, count)
    noisy_history = history + rng.standard_normal(history.shape) * sigma_p[:, None, None]
    noisy_velocity = velocity + rng.standard_normal(velocity.shape) * sigma_v[:, None]
    # the target is where the vehicle goes from its *observed* newest position
    target = future + (history[:, -1] - noisy_history[:, -1])[:, None, :]
    feats, rotation = features(noisy_history, noisy_velocity, spacing.astype(float), step_s)
    local_target = np.einsum("nij,nhj->nhi", rotation, target)
    horizon = np.arange(1, HORIZON + 1) * step_s
    cv = np.einsum("nij,nj->ni", rotation, noisy_velocity)[:, None, :] * horizon[None, :, None]
    return feats, local_target.astype(np.float32), rotation, cv


def ade_fde(predicted: NDArray, target: NDArray) -> tuple[float, float]:
    error = np.linalg.norm(predicted - target, axis=-1)
    return float(error.mean()), float(error[:, -1].mean())


def associate(
    frame: NDArray,
    xy: NDArray,
    velocity: NDArray,
    class_id: NDArray,
    keys: NDArray,
    dt_s: float,
    gate_m: float,
) -> NDArray:
    """Each key detection's predecessor in the previous key frame (row index, -1 if none).

    Detections of consecutive key frames are linked by mutual nearest neighbours: the
    previous frame's detections are moved forward at their own velocity (a constant-velocity
    gate), then a pair is linked when each is the other's nearest of the same class within
    ``gate_m``. All key-frame pairs are matched at once.
    """
    index_of_key = np.full(int(keys.max()) + 1, -1)
    index_of_key[keys] = np.arange(len(keys))
    q = index_of_key[frame]  # key-frame number of each row
    counts = np.bincount(q, minlength=len(keys))
    width = int(counts.max()) if len(frame) else 0
    slot = np.arange(len(frame)) - np.repeat(np.cumsum(counts) - counts, counts)
    table = np.full((len(keys), width), -1)
    table[q, slot] = np.arange(len(frame))
    guess = xy + velocity * dt_s
    predecessor = np.full(len(frame), -1)
    if len(keys) < 2 or width == 0:
        return predecessor
    prev_rows, next_rows = table[:-1], table[1:]  # (pairs, width)
    pv, nv = prev_rows >= 0, next_rows >= 0
    p, n = np.maximum(prev_rows, 0), np.maximum(next_rows, 0)
    distance = np.hypot(
        guess[p][:, :, None, 0] - xy[n][:, None, :, 0],
        guess[p][:, :, None, 1] - xy[n][:, None, :, 1],
    )  # (pairs, prev, next)
    ok = pv[:, :, None] & nv[:, None, :] & (class_id[p][:, :, None] == class_id[n][:, None, :])
    pairs, prev_slot, next_slot = mutual_nearest(
        np.where(ok & (distance < gate_m), distance, np.inf)
    )
    predecessor[next_rows[pairs, next_slot]] = prev_rows[pairs, prev_slot]
    return predecessor


def trained_predictor(cache_dir: str | Path | None) -> Predictor | None:
    """The predictor `+experiment=predictor` trained into ``<cache_dir>/predictor/``, if any
    (the configuration evaluator's and the driving environment's)."""
    weights = Path(cache_dir) / "predictor" / "current.pt" if cache_dir else None
    return Predictor.load(weights) if weights is not None and weights.is_file() else None


class Predictor:
    """The trained network with the tracker, used by the configuration evaluator."""

    def __init__(self, net: TrajectoryNet, gate_m: float = 3.0) -> None:
        self.net = net.eval()
        self.gate_m = gate_m
        from enead.energy.flops import measure_flops

        self.flops_per_object = measure_flops(self.net, torch.zeros(1, FEATURES))

    @classmethod
    def load(cls, path: str | Path) -> Predictor:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(
                f"no trained trajectory predictor at {path}: train it with "
                "`python -m enead.train +experiment=predictor`"
            )
        state = torch.load(path, map_location="cpu", weights_only=True)
        net = TrajectoryNet(hidden=int(state["hidden"]))
        net.load_state_dict(state["state_dict"])
        return cls(net)

    def fill(
        self, clip: Clip, key: Boxes, key_of_frame: NDArray, step_s: float
    ) -> tuple[Boxes, float]:
        """Every frame's boxes from key-frame detections, skipped frames predicted."""
        from enead.perception.configuration import expand_rows, fill_linear

        linear = fill_linear(clip, key, key_of_frame)
        predicted = self.predict_keys(clip, key, key_of_frame, step_s)
        if predicted is None:
            return linear, 0.0
        source, _ = expand_rows(key, key_of_frame)
        frame = linear.frame
        lag = frame - key.frame[source]
        predicted.place(linear, source, lag, clip.ego_heading_rad[frame], clip.ego_xy[frame])
        return linear, predicted.flops

    def predict_keys(
        self, clip: Clip, key: Boxes, key_of_frame: NDArray, step_s: float
    ) -> PredictedKeys | None:
        """Each key detection's track followed back over the key frames and, where it spans
        HISTORY of them, its next HORIZON frames predicted by the network (None: no track is
        that long, or one key frame only). Reads only the key frames' ego poses."""
        keys = np.unique(key_of_frame)
        if len(keys) < 2:
            return None
        spacing = int(keys[1] - keys[0])
        heading = clip.ego_heading_rad
        # key detections in global coordinates
        f = key.frame
        global_xy, gv = to_global(key.translation[:, :2], key.velocity, clip.ego_xy[f], heading[f])
        gx, gy = global_xy[:, 0], global_xy[:, 1]
        predecessor = associate(f, global_xy, gv, key.class_id, keys, spacing * step_s, self.gate_m)
        chain = [np.arange(len(key))]
        for _ in range(HISTORY - 1):  # follow the links back to the older key frames
            back = chain[-1]
            chain.append(np.where(back >= 0, predecessor[np.maximum(back, 0)], -1))
        valid = np.all(np.stack(chain) >= 0, axis=0)
        predicted_rows = np.flatnonzero(valid)
        if len(predicted_rows) == 0:
            return None
        rows = np.stack(chain[::-1], axis=1)[predicted_rows]  # oldest first
        positions = np.stack([gx[rows], gy[rows]], axis=-1)
        feats, rotation = features(
            positions, gv[predicted_rows], np.full(len(predicted_rows), float(spacing)), step_s
        )
        with torch.no_grad():
            local = self.net(torch.from_numpy(feats)).numpy()
        index = np.full(len(key), -1)
        index[predicted_rows] = np.arange(len(predicted_rows))
        return PredictedKeys(
            gx,
            gy,
            index,
            np.einsum("nji,nhj->nhi", rotation, local),  # back to global axes
            float(self.flops_per_object * len(predicted_rows)),
        )


@dataclass
class PredictedKeys:
    """The network's predictions for the key detections (Predictor.predict_keys)."""

    gx: NDArray  # each key detection's global position
    gy: NDArray
    index: NDArray  # each key detection's row in ``displacement`` (-1: not predicted)
    displacement: NDArray  # (predicted, HORIZON, 2) global displacements, frames 1..HORIZON
    flops: float  # the network's, for every predicted detection

    def place(
        self, out: Boxes, source: NDArray, lag: NDArray, heading_rad: NDArray, ego_xy: NDArray
    ) -> None:
        """Replace, in place, the linear boxes ``out`` by the predictions where a skipped
        frame lies within the horizon of a predicted detection. Per row of ``out``: the key
        row it was filled from, the frames since that key frame, and its frame's ego pose."""
        index = self.index
        use = (lag > 0) & (lag <= HORIZON) & (index[source] >= 0)
        which, horizon = index[source[use]], lag[use] - 1
        pos = (
            np.column_stack([self.gx[source[use]], self.gy[source[use]]])
            + self.displacement[which, horizon]
        )
        th = heading_rad[use]
        delta = pos - ego_xy[use]
        out.translation[use, 0] = np.cos(th) * delta[:, 0] + np.sin(th) * delta[:, 1]
        out.translation[use, 1] = -np.sin(th) * delta[:, 0] + np.cos(th) * delta[:, 1]
