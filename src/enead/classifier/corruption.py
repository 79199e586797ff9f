"""Weather and light on a clean camera image, by albumentations, at the scenario's severity.

Each scenario condition of the world (enead.world.scenario.CONDITIONS) maps to the corruptions
that the same condition inflicts on the detectors' cameras; severity 1-3 scales them as
MultiCorrupt and RoboBEV scale theirs (light, moderate, heavy). Clear weather is left clean
apart from the sensor noise every camera has. The table is the single place where image
quality meets the detector emulators' condition model: both read the scenario's
(condition, severity) and nothing else.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from enead.world.scenario import CONDITIONS

SEVERITIES = (1, 2, 3)


def _transforms(condition: str, severity: int, image_height: int) -> list[Any]:
    import albumentations as A

    s = severity - 1  # index into the per-severity parameters
    sensor_noise = A.GaussNoise(std_range=(0.01, 0.02), p=1.0)
    if condition == "clear":
        return [sensor_noise]
    if condition == "rain":
        kind = ("drizzle", "heavy", "torrential")[s]
        return [
            A.RandomRain(
                slant_range=(-8, 8),
                drop_length=max(2, image_height // (10, 7, 5)[s]),
                drop_width=1,
                blur_value=(3, 3, 5)[s],
                brightness_coefficient=(0.9, 0.8, 0.7)[s],
                rain_type=kind,
                p=1.0,
            ),
            sensor_noise,
        ]
    if condition == "fog":
        coef = ((0.25, 0.35), (0.45, 0.55), (0.65, 0.75))[s]
        return [A.RandomFog(fog_coef_range=coef, alpha_coef=0.1, p=1.0), sensor_noise]
    if condition == "snow":
        points = ((0.1, 0.2), (0.2, 0.3), (0.3, 0.45))[s]
        return [
            A.RandomSnow(snow_point_range=points, brightness_coeff=2.0, method="bleach", p=1.0),
            A.RandomBrightnessContrast(
                brightness_limit=(0.0, 0.0), contrast_limit=((-0.1, -0.2, -0.3)[s],) * 2, p=1.0
            ),
            sensor_noise,
        ]
    if condition == "night":
        # Low light: darker, lower contrast and a noisier sensor at higher gain.
        darken = (-0.35, -0.5, -0.65)[s]
        return [
            A.RandomBrightnessContrast(
                brightness_limit=(darken, darken), contrast_limit=(-0.3, -0.3), p=1.0
            ),
            A.GaussNoise(std_range=((0.03, 0.04), (0.05, 0.07), (0.08, 0.1))[s], p=1.0),
        ]
    raise ValueError(f"condition {condition!r} is unknown; allowed: {list(CONDITIONS)}")


def corrupt(image: NDArray, condition: str, severity: int, seed: int) -> NDArray:
    """``image`` (H, W, 3 uint8 RGB) as a camera sees it under the condition; deterministic
    for a given ``seed``."""
    import albumentations as A

    if condition not in CONDITIONS:
        raise ValueError(f"condition {condition!r} is unknown; allowed: {list(CONDITIONS)}")
    allowed = (0,) if condition == "clear" else SEVERITIES
    if severity not in allowed:
        raise ValueError(f"severity {severity} for {condition!r}: allowed {list(allowed)}")
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) uint8 image, got {image.shape} {image.dtype}")
    pipeline = A.Compose(
        _transforms(condition, max(severity, 1), image.shape[0]), seed=int(seed) % (2**32)
    )
    return pipeline(image=image)["image"]
