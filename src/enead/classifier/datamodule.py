"""The image manifest as a LightningDataModule: train / val (by scenario) / test splits.

Images are decoded once at set-up into uint8 tensors (a few hundred MB at the default size),
so an epoch costs no decoding and a missing or corrupt file fails before training starts,
with its name. The validation scenarios are a share of the training scenarios, drawn per
level, so that no scenario's frames sit on both sides.
"""

from __future__ import annotations

import logging

import numpy as np
import pytorch_lightning as pl
import torch
from torch.utils.data import DataLoader, TensorDataset

from enead.classifier.dataset import ImageDataError, ImageItem, ImageManifest, read_image

log = logging.getLogger(__name__)


def _tensors(items: list[ImageItem], image_hw: tuple[int, int]) -> TensorDataset:
    from tqdm.auto import tqdm

    images = np.empty((len(items), 3, *image_hw), dtype=np.uint8)
    for index, item in enumerate(tqdm(items, desc="loading images", unit="image", leave=False)):
        images[index] = read_image(item.path, image_hw).transpose(2, 0, 1)
    labels = torch.tensor([item.level - 1 for item in items], dtype=torch.long)  # 0-based
    return TensorDataset(torch.from_numpy(images), labels)


def validation_scenarios(manifest: ImageManifest, share: float, seed: int) -> set[str]:
    """Keys of the training scenarios held out for validation: ``share`` of each level."""
    rng = np.random.default_rng(seed)
    held = set()
    for level in range(1, manifest.levels + 1):
        keys = sorted(
            s["key"] for s in manifest.scenarios if s["split"] == "train" and s["level"] == level
        )
        count = int(round(share * len(keys)))
        held.update(rng.permutation(keys)[:count].tolist())
    return held


class ScenarioImageDataModule(pl.LightningDataModule):
    def __init__(
        self,
        manifest: ImageManifest,
        batch_size: int,
        val_share: float,
        seed: int,
        workers: int = 0,
    ) -> None:
        super().__init__()
        self.manifest, self.batch_size, self.val_share = manifest, batch_size, val_share
        self.seed, self.workers = seed, workers
        self.train_set = self.val_set = self.test_set = None
        self.test_scenarios: list[str] = []  # scenario key of each test image, in order

    def setup(self, stage: str | None = None) -> None:
        if self.train_set is not None:
            return
        manifest = self.manifest
        held = validation_scenarios(manifest, self.val_share, self.seed)
        train_items = manifest.items("train")
        train = [i for i in train_items if i.scenario not in held]
        val = [i for i in train_items if i.scenario in held]
        test = manifest.items("test")
        for name, items in (("train", train), ("test", test)):
            if not items:
                raise ImageDataError(f"{manifest.path}: the {name} split has no images")
        self.train_set = _tensors(train, manifest.image_hw)
        self.val_set = _tensors(val, manifest.image_hw) if val else None
        self.test_set = _tensors(test, manifest.image_hw)
        self.test_scenarios = [item.scenario for item in test]
        log.info("images: %d train, %d val, %d test", len(train), len(val), len(test))

    def _loader(self, data: TensorDataset, shuffle: bool) -> DataLoader:
        generator = torch.Generator().manual_seed(self.seed)
        return DataLoader(
            data,
            batch_size=self.batch_size,
            shuffle=shuffle,
            generator=generator,
            num_workers=self.workers,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader(self.train_set, shuffle=True)

    def val_dataloader(self) -> DataLoader | list:
        return self._loader(self.val_set, shuffle=False) if self.val_set is not None else []

    def test_dataloader(self) -> DataLoader:
        return self._loader(self.test_set, shuffle=False)
