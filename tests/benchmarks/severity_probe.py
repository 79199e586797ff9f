"""Is a level's severity in the images, and does Swin-T's first LayerNorm hide it?

    .venv/bin/python tests/benchmarks/severity_probe.py MANIFEST [seed [CHECKPOINT]]

MANIFEST is a classifier image manifest (a classifier run's metrics.json
``dataset.manifest``). Three linear probes (standardised features, multinomial logistic
regression; trained on the manifest's training scenarios, scored on its test scenarios) read
the level from:

1. ``pixels``: image statistics a camera's exposure meter would have: per channel the mean,
   std and 5/50/95 % quantiles, and per camera tile the mean, std and mean absolute
   Laplacian (local contrast: the fog model scales the scene's edges by m / (m + c) while
   its haze is smooth).
2. ``tokens before norm``: a Swin-T (timm, the classifier's encoder, random init, seeded)
   patch embedding's convolution output, each channel's mean and std over the tokens.
3. ``tokens after norm``: the same tokens after the patch embedding's LayerNorm, which
   divides every token by its own scale across channels: a patch whose contrast is scaled
   by a embeds as a * W x + b, and the norm leaves mostly its direction.

With CHECKPOINT (a classifier trained on this manifest, its checkpoints/last.ckpt), two
more readings: 4. ``trained encoder``: the same probe on the trained encoder's pooled
features (what its head sees); 5. the trained classifier's own argmax per true level on its
*training* images and on its test images (underfitting or not generalising).

Prints each probe's test accuracy per true level and per scene kind of levels 2-4. If the
pixel probe reads fog/3 and night/1 where the trained network does not, the severity is in
the images and the network's features drop it; if the tokens probe falls from before to
after the norm, the norm is where. An analysis, not a code path.
"""

from __future__ import annotations

import sys

import numpy as np

from enead.classifier.dataset import ImageManifest, read_image


def load_images(manifest: ImageManifest) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    images, levels, kinds, train = [], [], [], []
    for scenario in manifest.scenarios:
        kind = f"{scenario['condition']}/{scenario['severity']}"
        for image in scenario["images"]:
            images.append(read_image(manifest.path.parent / image["file"], manifest.image_hw))
            levels.append(int(scenario["level"]))
            kinds.append(kind)
            train.append(scenario["split"] == "train")
    return np.stack(images), np.array(levels), np.array(kinds), np.array(train)


def pixel_features(images: np.ndarray) -> np.ndarray:
    import cv2

    x = images.astype(np.float64) / 255.0  # (N, H, W, 3)
    n, h, w, _ = x.shape
    flat = x.reshape(n, -1, 3)
    features = [flat.mean(axis=1), flat.std(axis=1)]
    features += [np.quantile(flat, q, axis=1) for q in (0.05, 0.5, 0.95)]
    grey = x.mean(axis=3)
    laplace = np.stack([np.abs(cv2.Laplacian(g, cv2.CV_64F)) for g in grey])
    th, tw = h // 2, w // 3
    for row in range(2):
        for col in range(3):
            tile = (slice(None), slice(row * th, (row + 1) * th), slice(col * tw, (col + 1) * tw))
            features += [
                grey[tile].mean(axis=(1, 2))[:, None],
                grey[tile].std(axis=(1, 2))[:, None],
                laplace[tile].mean(axis=(1, 2))[:, None],
            ]
    return np.hstack(features)


def token_features(images: np.ndarray, image_hw: tuple[int, int], seed: int):
    import timm
    import torch

    torch.manual_seed(seed)
    encoder = timm.create_model(
        "swin_tiny_patch4_window7_224", pretrained=False, num_classes=0, img_size=image_hw
    ).eval()
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)  # the classifier's input
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    before, after = [], []
    with torch.no_grad():
        for start in range(0, len(images), 256):
            batch = torch.from_numpy(images[start : start + 256]).permute(0, 3, 1, 2)
            x = (batch.float() / 255.0 - mean) / std
            tokens = encoder.patch_embed.proj(x).permute(0, 2, 3, 1).flatten(1, 2)  # (B, T, C)
            normed = encoder.patch_embed.norm(tokens)
            for out, t in ((before, tokens), (after, normed)):
                out.append(torch.cat([t.mean(dim=1), t.std(dim=1)], dim=1).numpy())
    return np.vstack(before), np.vstack(after)


def probe(name: str, features: np.ndarray, levels, kinds, train) -> None:
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=5000, C=1.0))
    model.fit(features[train], levels[train])
    predicted, truth, test_kinds = model.predict(features[~train]), levels[~train], kinds[~train]
    per_level = [f"{(predicted[truth == k] == k).mean():.3f}" for k in sorted(set(truth))]
    print(f"\n{name} ({features.shape[1]} features): test accuracy "
          f"{(predicted == truth).mean():.3f}; per true level {' / '.join(per_level)}")  # fmt: skip
    for kind in sorted(set(test_kinds)):
        rows = test_kinds == kind
        level = truth[rows][0]
        if level == 1:
            continue
        counts = np.bincount(predicted[rows], minlength=levels.max() + 1)[1:]
        print(f"  {kind} (level {level}): {rows.sum()} images -> levels 1..k {counts.tolist()}")


def trained_readings(checkpoint: str, images, levels, kinds, train) -> None:
    import torch

    from enead.classifier.model import DifficultyClassifier

    torch.set_num_threads(2)
    module = DifficultyClassifier.load_from_checkpoint(checkpoint, map_location="cpu").eval()
    features, argmax = [], []
    with torch.no_grad():
        for start in range(0, len(images), 256):
            batch = torch.from_numpy(images[start : start + 256]).permute(0, 3, 1, 2)
            encoded = module.encode(batch).float()
            features.append(encoded.numpy())
            argmax.append(module.head(encoded).argmax(dim=1).numpy() + 1)
    probe("trained encoder", np.vstack(features), levels, kinds, train)
    predicted = np.concatenate(argmax)
    for split, rows in (("training", train), ("test", ~train)):
        per_level = [
            f"{(predicted[rows & (levels == k)] == k).mean():.3f}" for k in sorted(set(levels))
        ]
        print(f"\ntrained classifier's argmax on its {split} images: "
              f"{(predicted[rows] == levels[rows]).mean():.3f}; per true level "
              f"{' / '.join(per_level)}")  # fmt: skip
        for kind in ("fog/3", "night/1"):
            at = rows & (kinds == kind)
            counts = np.bincount(predicted[at], minlength=levels.max() + 1)[1:]
            print(f"  {kind}: {at.sum()} images -> levels 1..k {counts.tolist()}")


def main(manifest_path: str, seed: int = 0, checkpoint: str | None = None) -> None:
    manifest = ImageManifest.load(manifest_path)
    images, levels, kinds, train = load_images(manifest)
    print(
        f"{len(images)} images of {manifest.image_hw}: {train.sum()} train, {(~train).sum()} test"
    )
    probe("pixels", pixel_features(images), levels, kinds, train)
    before, after = token_features(images, manifest.image_hw, seed)
    probe("tokens before norm", before, levels, kinds, train)
    probe("tokens after norm", after, levels, kinds, train)
    if checkpoint:
        trained_readings(checkpoint, images, levels, kinds, train)


if __name__ == "__main__":
    main(
        sys.argv[1],
        int(sys.argv[2]) if len(sys.argv) > 2 else 0,
        sys.argv[3] if len(sys.argv) > 3 else None,
    )
