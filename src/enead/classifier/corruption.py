"""Weather and light on a clean camera image, by albumentations, at the scenario's severity.

Each scenario condition of the world (enead.world.scenario.CONDITIONS) maps to the corruptions
that the same condition inflicts on the detectors' cameras; severity 1-3 scales them as
MultiCorrupt and RoboBEV scale theirs (light, moderate, heavy). Clear weather is left clean
apart from the sensor noise every camera has. Fog is drawn as the benchmarks that calibrate the
detectors' fog draw it (:func:`fog`), not with albumentations' RandomFog, whose scattered
haze patches left a small fog image nearly as clear as a clear one. The table is the single
place where image quality meets the detector emulators' condition model: both read the
scenario's (condition, severity) and nothing else.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from enead.world.scenario import CONDITIONS

SEVERITIES = (1, 2, 3)

# imagecorruptions' fog (Hendrycks and Dietterich), which nuScenes-C (RoboBEV, the source of
# the camera models' fog figures) applies and MultiCorrupt's camera fog builds on: haze of
# strength c over the image, then rescaled by m / (m + c). Its severities 1 / 3 / 5 stand for
# our 1 / 2 / 3 (light / moderate / heavy; RoboBEV's three levels span its five).
FOG_STRENGTH = (1.5, 2.5, 3.0)
FOG_DECAY = (2.0, 1.7, 1.4)  # octave amplitude ratio of the haze: lower is patchier


def fractal_haze(height: int, width: int, decay: float, rng: np.random.Generator) -> NDArray:
    """Smooth random haze in [0, 1]: octaves of bilinearly upsampled uniform noise on grids of
    2, 4, 8, ... cells, each octave's amplitude 1 / ``decay`` of the one before."""
    import cv2

    haze = np.zeros((height, width), dtype=np.float32)
    amplitude, cells = 1.0, 2
    while cells <= 2 * max(height, width):
        grid = rng.uniform(-1.0, 1.0, (cells + 1, cells + 1)).astype(np.float32)
        haze += amplitude * cv2.resize(grid, (width, height), interpolation=cv2.INTER_LINEAR)
        amplitude /= decay
        cells *= 2
    haze -= haze.min()
    return haze / max(float(haze.max()), 1e-12)


def fog(image: NDArray, severity: int, rng: np.random.Generator) -> NDArray:
    """x -> (x + c h) m / (m + c) for x in [0, 1], haze h, strength c and the image's maximum m:
    the scene keeps m / (m + c) of its contrast (a third to a quarter), under a whitish veil."""
    strength = FOG_STRENGTH[severity - 1]
    x = image.astype(np.float32) / 255.0
    top = float(x.max())
    haze = fractal_haze(*image.shape[:2], FOG_DECAY[severity - 1], rng)
    foggy = (x + strength * haze[..., None]) * top / (top + strength)
    return np.clip(np.rint(foggy * 255.0), 0, 255).astype(np.uint8)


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
        return [sensor_noise]  # after fog(), which corrupt() applies first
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
    if condition == "fog":
        image = fog(image, severity, np.random.default_rng([int(seed) % (2**32), 7]))
    pipeline = A.Compose(
        _transforms(condition, max(severity, 1), image.shape[0]), seed=int(seed) % (2**32)
    )
    return pipeline(image=image)["image"]
