"""The classifier's images and labels: rendering against the pinhole model, corruptions,
levels, the manifest and its error messages."""

from __future__ import annotations

import json

import numpy as np
import pytest

from enead.classifier.corruption import corrupt
from enead.classifier.dataset import (
    ImageDataError,
    ImageManifest,
    frames_of,
    read_image,
)
from enead.classifier.render import CAMERA_HEIGHT_M, CLASS_COLOURS, RoadGeometry, SurroundRenderer
from enead.perception.difficulty import assign_levels
from enead.world.clip import Clip

TILE = (96, 128)


def one_box_clip(center, size_wlh=(2.46, 6.74, 2.73), class_id=1, yaw=0.0) -> Clip:
    """One frame, the ego in lane 1 of 3, one box (a truck by default) at ``center``."""
    one = np.zeros(1)
    return Clip(
        one,
        np.zeros((1, 2)),
        one,
        np.full(1, 25.0),
        one,
        np.ones(1, dtype=np.int8),
        one,
        one,
        np.array([0, 1], dtype=np.int64),
        np.array([center], dtype=float),
        np.array([size_wlh], dtype=float),
        np.array([yaw]),
        np.zeros((1, 2)),
        np.array([class_id], dtype=np.int8),
        np.array([7]),
        np.array([20.0]),
        np.zeros(1),
        np.zeros(1),
        np.zeros(2),
    )


def _tile(image, row, col):
    h, w = TILE
    return image[row * h : (row + 1) * h, col * w : (col + 1) * w]


def _mask(tile, colour, tolerance=3.0):
    return np.all(np.abs(tile.astype(float) - colour) <= tolerance, axis=-1)


def crowded_clip(frames: int, boxes: int, seed: int) -> Clip:
    """``frames`` frames of ``boxes`` random vehicles each, near and far, ahead, beside and
    behind (some inside a camera's near plane), any yaw, the ego in changing lanes."""
    rng = np.random.default_rng(seed)
    n = frames * boxes
    f = np.arange(frames, dtype=float)
    size = [rng.uniform(1.7, 2.6, n), rng.uniform(3.8, 12.0, n), rng.uniform(1.4, 3.5, n)]
    return Clip(
        f * 0.05,
        np.zeros((frames, 2)),
        np.zeros(frames),
        np.full(frames, 25.0),
        np.zeros(frames),
        rng.integers(0, 3, frames).astype(np.int8),
        rng.uniform(-0.8, 0.8, frames),
        rng.uniform(0.0, 500.0, frames),
        np.arange(0, n + 1, boxes, dtype=np.int64),
        np.column_stack([rng.uniform(-50, 50, n), rng.uniform(-12, 12, n), np.full(n, 0.8)]),
        np.column_stack(size),
        rng.uniform(-np.pi, np.pi, n),
        np.zeros((n, 2)),
        rng.integers(0, 3, n).astype(np.int8),
        rng.integers(0, 10_000, n),
        np.zeros(n),
        np.zeros(n),
        np.zeros(1),
        np.zeros(2),
    )  # fmt: skip


@pytest.mark.parametrize("lanes, tile", [(3, (24, 32)), (2, (48, 64)), (4, (16, 24))])
def test_the_renderer_gives_its_reference_images_bit_for_bit(lanes, tile):
    """The classifier was trained on these images: sharing the background's and the boxes'
    work across cameras must not move a pixel (tests/reference_render.py is the code before)."""
    from .reference_render import render as reference

    renderer = SurroundRenderer(RoadGeometry(lanes, 3.75), tile)
    clip = crowded_clip(12, 14, seed=lanes)
    for frame in range(clip.frames):
        assert np.array_equal(renderer.render(clip, frame), reference(renderer, clip, frame))


def test_a_box_ahead_projects_where_the_pinhole_model_puts_it():
    renderer = SurroundRenderer(RoadGeometry(3, 3.75), TILE)
    distance, size = 20.0, (2.46, 6.74, 2.73)
    image = renderer.render(one_box_clip((distance, 0.0, size[2] / 2)), 0)
    assert image.shape == (2 * TILE[0], 3 * TILE[1], 3) and image.dtype == np.uint8
    front = _tile(image, 0, 1)
    # Its back face is lit with the 'end' shade: colour * 0.82 (within anti-aliasing).
    face = _mask(front, CLASS_COLOURS[1] * 0.82)
    rows, cols = np.nonzero(face)
    near = distance - size[1] / 2  # the face nearest the camera
    focal = (TILE[1] / 2) / np.tan(np.radians(35.0))
    width_px = focal * size[0] / near
    top_px = TILE[0] / 2 - focal * (size[2] - CAMERA_HEIGHT_M) / near
    bottom_px = TILE[0] / 2 + focal * CAMERA_HEIGHT_M / near
    assert cols.max() - cols.min() + 1 == pytest.approx(width_px, abs=2.0)
    assert (cols.max() + cols.min() + 1) / 2 == pytest.approx(TILE[1] / 2, abs=1.0)
    assert rows.min() == pytest.approx(top_px, abs=1.5)
    assert rows.max() + 1 == pytest.approx(bottom_px, abs=1.5)
    # Nowhere else: not in the back camera, nor behind the ego.
    assert not _mask(_tile(image, 1, 1), CLASS_COLOURS[1] * 0.82).any()


def test_a_box_behind_shows_in_the_back_camera_only():
    renderer = SurroundRenderer(RoadGeometry(3, 3.75), TILE)
    image = renderer.render(one_box_clip((-15.0, 0.0, 1.4), class_id=2), 0)
    colours = [CLASS_COLOURS[2] * shade for shade in (0.82, 0.7, 1.0)]
    seen = {
        (row, col): any(_mask(_tile(image, row, col), c).sum() > 5 for c in colours)
        for row in range(2)
        for col in range(3)
    }
    assert seen[(1, 1)] and sum(seen.values()) == 1


def test_lane_markings_sit_on_the_lane_boundaries():
    renderer = SurroundRenderer(RoadGeometry(3, 3.75), TILE)
    image = renderer.render(one_box_clip((-200.0, 0.0, 1.4)), 0).astype(float)
    front = _tile(image, 0, 1)
    # The ego is centred in lane 1 of 3: edge lines 5.625 m to each side, so symmetric.
    focal = (TILE[1] / 2) / np.tan(np.radians(35.0))
    row = int(TILE[0] / 2 + focal * CAMERA_HEIGHT_M / 15.0)  # the ground 15 m ahead
    bright = np.nonzero(front[row].mean(axis=1) > 150)[0]
    assert len(bright) >= 2
    assert bright.min() + bright.max() == pytest.approx(TILE[1] - 1, abs=3)
    # ... at the pinhole position of a line 5.625 m to the side, 15 m ahead
    assert TILE[1] / 2 - bright.min() == pytest.approx(focal * 5.625 / 15.0, abs=2.0)


def test_corruptions_are_deterministic_and_grow_with_severity():
    renderer = SurroundRenderer(RoadGeometry(3, 3.75), (48, 64))
    clean = renderer.render(one_box_clip((20.0, 0.0, 1.4)), 0)
    assert np.array_equal(corrupt(clean, "fog", 2, 5), corrupt(clean, "fog", 2, 5))
    assert not np.array_equal(corrupt(clean, "rain", 2, 5), corrupt(clean, "rain", 2, 6))
    brightness = [corrupt(clean, "night", s, 1).mean() for s in (1, 2, 3)]
    assert clean.mean() > brightness[0] > brightness[1] > brightness[2]
    contrast = [corrupt(clean, "fog", s, 1).std() for s in (1, 2, 3)]
    assert clean.std() > contrast[0] > contrast[1] > contrast[2]
    assert np.abs(corrupt(clean, "clear", 0, 1).astype(float) - clean).mean() < 6.0
    with pytest.raises(ValueError, match="allowed"):
        corrupt(clean, "hail", 1, 0)
    with pytest.raises(ValueError, match="severity 0"):
        corrupt(clean, "fog", 0, 0)


def test_fog_keeps_the_benchmark_share_of_the_scene_contrast():
    """imagecorruptions' fog model: out = (x + c h) m / (m + c). Two scenes under the same
    haze (same seed, same maximum m) differ by exactly (x1 - x2) m / (m + c) (sensor noise is
    the same draw and cancels), so the scene keeps m / (m + c) of its contrast; and the veil
    is visible: light fog moves a rendered scene's pixels by over 30 grey levels on average
    (albumentations' RandomFog, used before, by 4: no more than the sensor noise)."""
    from enead.classifier.corruption import FOG_STRENGTH

    rng = np.random.default_rng(0)
    first = rng.integers(60, 140, (48, 96, 3)).astype(np.uint8)
    second = rng.integers(60, 140, (48, 96, 3)).astype(np.uint8)
    first[0, 0], second[0, 0] = 200, 200  # the same maximum m = 200 / 255
    m = 200 / 255
    for severity, c in zip((1, 2, 3), FOG_STRENGTH, strict=True):
        one = corrupt(first, "fog", severity, 11).astype(float)
        two = corrupt(second, "fog", severity, 11).astype(float)
        expected = (first.astype(float) - second.astype(float)) * m / (m + c)
        assert np.abs((one - two) - expected).max() <= 2.0  # rounding of two uint8 images
    renderer = SurroundRenderer(RoadGeometry(3, 3.75), (48, 64))
    clean = renderer.render(one_box_clip((20.0, 0.0, 1.4)), 0)
    assert np.abs(corrupt(clean, "fog", 1, 3).astype(float) - clean).mean() > 30.0


def test_levels_are_equal_groups_by_nds_best_first():
    nds = [0.5, 0.1, 0.9, 0.3, 0.7, 0.2, 0.8, 0.4]
    assert assign_levels(nds, 4) == [2, 4, 1, 3, 2, 4, 1, 3]
    assert assign_levels([0.5, 0.5, 0.1], 2) == [1, 1, 2]  # ties by position; sizes 2 + 1
    with pytest.raises(ValueError, match="cannot fill 4"):
        assign_levels([0.5, 0.4, 0.3], 4)


def test_frames_are_spread_over_the_clip():
    assert frames_of(400, 4) == [50, 150, 250, 350]
    assert frames_of(3, 10) == [0, 1, 2]


def _manifest(tmp_path, images, **overrides):
    data = {
        "format_version": 1,
        "kind": "enead-classifier-images",
        "levels": 2,
        "image_hw": [8, 12],
        "scenarios": [
            {"key": "a", "split": "train", "level": 1, "images": images},
            {"key": "b", "split": "test", "level": 2, "images": [{"file": "good.png"}]},
        ],
    }
    data.update(overrides)
    path = tmp_path / "manifest.json"
    path.write_text(json.dumps(data))
    return path


def test_manifest_errors_name_what_is_wrong(tmp_path):
    with pytest.raises(ImageDataError, match="does not exist"):
        ImageManifest.load(tmp_path / "nope.json")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ImageDataError, match="bad.json is not readable JSON"):
        ImageManifest.load(tmp_path / "bad.json")
    with pytest.raises(ImageDataError, match="not an EneAD image manifest"):
        ImageManifest.load(_manifest(tmp_path, [], kind="other"))
    bad_level = _manifest(
        tmp_path, [], scenarios=[{"key": "a", "split": "train", "level": 3, "images": []}]
    )
    with pytest.raises(ImageDataError, match=r"scenarios\[0\]: level 3 is outside 1..2"):
        ImageManifest.load(bad_level)
    bad_split = _manifest(
        tmp_path, [], scenarios=[{"key": "a", "split": "val", "level": 1, "images": []}]
    )
    with pytest.raises(ImageDataError, match="split 'val'"):
        ImageManifest.load(bad_split)


def test_missing_corrupt_or_wrongly_sized_images_fail_with_their_name(tmp_path):
    import cv2

    from enead.classifier.datamodule import ScenarioImageDataModule

    good = tmp_path / "good.png"
    cv2.imwrite(str(good), np.zeros((8, 12, 3), np.uint8))
    assert read_image(good, (8, 12)).shape == (8, 12, 3)
    with pytest.raises(ImageDataError, match="good.png is 12x8 px; the manifest says 10x8"):
        read_image(good, (8, 10))
    broken = tmp_path / "broken.png"
    broken.write_bytes(good.read_bytes()[:20])
    for name, message in (
        ("missing.png", "missing.png is missing"),
        ("broken.png", "broken.png is corrupt"),
    ):
        manifest = ImageManifest.load(_manifest(tmp_path, [{"file": "good.png"}, {"file": name}]))
        data = ScenarioImageDataModule(manifest, batch_size=2, val_share=0.0, seed=0)
        with pytest.raises(ImageDataError, match=message):
            data.setup()


@pytest.mark.sumo
def test_dataset_build_labels_by_kind_and_regenerates_exactly_a_changed_scenario(tmp_path):
    from enead.classifier.dataset import ImageSetSettings, build_image_dataset
    from enead.config import compose_groups
    from enead.perception.levels import LevelSettings
    from enead.world.scenario import ScenarioSetSettings

    _, groups = compose_groups("world", "energy", "perception")
    settings = ImageSetSettings(
        scenarios=ScenarioSetSettings(count=8, duration_s=3.0),
        images_per_scenario=2,
        tile_hw=[16, 24],
        workers=0,
    )
    level_settings = LevelSettings(count=2, draws=2, workers=1)
    args = (
        groups["world"], groups["energy"], groups["perception"], settings, level_settings, 0,
        tmp_path,
    )  # fmt: skip
    manifest, stats = build_image_dataset(*args)
    assert stats["rendered"] == stats["scenarios"] == 8 and stats["reused"] == 0
    # every scenario carries its kind's level from the one levels artefact
    from enead.perception.levels import Levels

    levels = Levels.load(stats["levels"]["file"])
    specs = {r["key"]: r for r in levels.data["scenarios"]}
    for scenario in manifest.scenarios:
        assert scenario["level"] == specs[scenario["key"]]["level"]
    n = len(manifest.scenarios)
    assert manifest.image_hw == (32, 72)
    assert all(
        read_image(i.path, manifest.image_hw).shape == (32, 72, 3) for i in manifest.items("train")
    )
    # Reuse, then one changed file: exactly its scenario is rendered again, identically.
    assert build_image_dataset(*args)[1]["reused"] == n
    victim = manifest.path.parent / manifest.scenarios[3]["images"][1]["file"]
    original = victim.read_bytes()
    victim.write_bytes(original[: len(original) // 2])
    again, stats = build_image_dataset(*args)
    assert stats["rendered"] == 1 and victim.read_bytes() == original
    assert again.scenarios == manifest.scenarios
    # Interrupted before the manifest is written (it is written last): the finished scenarios'
    # images are reused once their checksums are verified; a changed one is rendered again.
    manifest.path.unlink()
    victim.write_bytes(b"not a png")
    resumed, stats = build_image_dataset(*args)
    assert stats["rendered"] == 1 and stats["reused"] == n - 1
    assert resumed.scenarios == manifest.scenarios and victim.read_bytes() == original


def test_a_manifests_checksums_are_verified_not_trusted(tmp_path):
    """Before, an image whose bytes differ from the manifest's sha256 trained unnoticed."""
    import hashlib

    import cv2

    good = tmp_path / "good.png"
    cv2.imwrite(str(good), np.zeros((8, 12, 3), np.uint8))
    digest = hashlib.sha256(good.read_bytes()).hexdigest()
    ImageManifest.load(_manifest(tmp_path, [{"file": "good.png", "sha256": digest}])).verify()
    wrong = ImageManifest.load(_manifest(tmp_path, [{"file": "good.png", "sha256": "0" * 64}]))
    with pytest.raises(ImageDataError, match=r"1 image\(s\) do not match.*good.png does not"):
        wrong.verify()
    gone = ImageManifest.load(_manifest(tmp_path, [{"file": "gone.png", "sha256": digest}]))
    with pytest.raises(ImageDataError, match="gone.png is missing"):
        gone.verify()
