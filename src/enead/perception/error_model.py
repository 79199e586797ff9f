"""The emulators' per-box error model as one compiled loop (numba).

The closed loop emulates a detector on a few boxes every frame, where numpy's per-call
overhead was most of the cost; this loop computes the same numbers (checked against the
numpy formulation it replaced, tests/reference_numpy.py, to 1e-9) from the same random
draws, which the caller keeps drawing with numpy's generator in the same order. The model
itself is described in enead.perception.emulator.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray


def error_constants(params, effect: tuple[float, float, float]) -> NDArray:
    """The model's constants for one condition (``effect``: logit offset, error scale, false-
    positive scale), in the order observe_rows() unpacks them."""
    d, e, s = params.detection, params.errors, params.scores
    logit_offset, error_scale, _ = effect
    return np.array(
        [
            d.base_logit,
            d.distance_logit,
            d.occlusion_logit,
            logit_offset,
            error_scale,
            e.translation_m,
            e.translation_per_m,
            e.lateral_ratio,
            e.size_log_std,
            e.yaw_std_rad,
            e.yaw_flip_prob,
            e.velocity_std_mps,
            e.attribute_error_prob,
            s.tp_offset,
            s.tp_quality,
            s.noise_std,
        ],
        dtype=np.float64,
    )


@numba.njit(cache=True)
def observe_rows(
    translation,
    size_wlh,
    yaw,
    velocity,
    class_id,
    attribute,
    occlusion,
    class_logit,
    constants,
    latent,
    errors,
    score_noise,
    flip,
    wrong,
    moving,
    stopped,
):
    """Every row's detection decision and, for all rows, the detected box's values.

    Returns (detected, translation, size_wlh, yaw, velocity, attribute, score), one row per
    ground-truth row; the caller keeps the detected rows.
    """
    (
        base,
        distance_logit,
        occlusion_logit,
        condition_logit,
        error_scale,
        translation_m,
        translation_per_m,
        lateral_ratio,
        size_log_std,
        yaw_std,
        flip_prob,
        velocity_std,
        attribute_error_prob,
        tp_offset,
        tp_quality,
        noise_std,
    ) = constants
    n = len(yaw)
    detected = np.empty(n, dtype=np.bool_)
    out_translation, out_size = translation.copy(), np.empty((n, 3))
    out_yaw, out_velocity = np.empty(n), np.empty((n, 2))
    out_attribute, score = np.empty(n, dtype=attribute.dtype), np.empty(n)
    for i in range(n):
        distance = math.hypot(translation[i, 0], translation[i, 1])
        logit = (
            base
            + distance_logit * distance / 50.0
            + occlusion_logit * occlusion[i]
            + class_logit[class_id[i]]
            + condition_logit
        )
        detected[i] = _ndtr(latent[i]) < 1.0 / (1.0 + math.exp(-logit))
        # centre: a radial (depth) error and a tangential one
        radial_std = (translation_m + translation_per_m * distance) * error_scale
        radial_x = translation[i, 0] / max(distance, 1e-6)
        radial_y = translation[i, 1] / max(distance, 1e-6)
        along, across = radial_std * errors[0, i], lateral_ratio * radial_std * errors[1, i]
        out_translation[i, 0] += radial_x * along + -radial_y * across
        out_translation[i, 1] += radial_y * along + radial_x * across
        for k in range(3):
            log_factor = size_log_std * error_scale * errors[2 + k, i]
            out_size[i, k] = size_wlh[i, k] * math.exp(log_factor)
        flipped = math.pi if flip[i] < flip_prob else 0.0
        angle = yaw[i] + yaw_std * error_scale * errors[6, i] + flipped
        out_yaw[i] = (angle + math.pi) % (2 * math.pi) - math.pi
        for k in range(2):
            out_velocity[i, k] = velocity[i, k] + velocity_std * error_scale * errors[7 + k, i]
        if wrong[i] < attribute_error_prob:
            out_attribute[i] = stopped if attribute[i] == moving else moving
        else:
            out_attribute[i] = attribute[i]
        score_logit = tp_offset + tp_quality * logit + noise_std * score_noise[i]
        score[i] = 1.0 / (1.0 + math.exp(-score_logit))
    return detected, out_translation, out_size, out_yaw, out_velocity, out_attribute, score


@numba.njit(cache=True, inline="always")
def _ndtr(x):
    """The standard normal CDF, as scipy.special.ndtr (cephes) computes it."""
    t = x * 0.7071067811865476
    z = abs(t)
    if z < 0.7071067811865476:
        return 0.5 + 0.5 * math.erf(t)
    y = 0.5 * math.erfc(z)
    return 1.0 - y if t > 0 else y


@numba.njit(cache=True)
def continue_states(previous_tracks, previous_state, tracks, state, rho, innovation):
    """The AR(1) step of the tracks seen before: ``state`` holds a fresh N(0, 1) row per
    track (a new track starts stationary); a track found in the sorted ``previous_tracks``
    becomes rho * its previous state + innovation * its fresh row (in place)."""
    if len(previous_tracks) == 0:
        return
    for i in range(len(tracks)):
        j = min(np.searchsorted(previous_tracks, tracks[i]), len(previous_tracks) - 1)
        if previous_tracks[j] == tracks[i]:
            for k in range(state.shape[1]):
                state[i, k] = rho[k] * previous_state[j, k] + innovation[k] * state[i, k]
