"""The classifier's stage pooling and the head refitted on the frozen encoder."""

from __future__ import annotations

import torch
from torch.utils.data import DataLoader, TensorDataset

from enead.classifier.head_refit import Standardise, refit_head
from enead.classifier.model import (
    DifficultyClassifier,
    EncoderSettings,
    StagePooledEncoder,
    create_encoder,
)

TINY_SWIN = {"embed_dim": 24, "depths": [1, 1, 1, 1], "num_heads": [1, 1, 1, 1]}
HW = (32, 64)


def module(refit_epochs: int = 0, stage_pooling: str = "none") -> DifficultyClassifier:
    torch.manual_seed(0)
    return DifficultyClassifier(
        {
            "timm_name": "swin_tiny_patch4_window7_224",
            "kwargs": TINY_SWIN,
            "stage_pooling": stage_pooling,
        },  # fmt: skip
        {"hidden": [32, 16], "dropout": 0.5, "refit_epochs": refit_epochs},
        {"passes": 10, "threshold": 0.02},
        {
            "lr": 3e-3,
            "weight_decay": 0.0,
            "warmup_epochs": 0.0,
            "label_smoothing": 0.0,
            "hflip": 0.5,
        },  # fmt: skip
        levels=2,
        image_hw=HW,
        mean=(0.5, 0.5, 0.5),
        std=(0.25, 0.25, 0.25),
    )


def test_stage_pooling_appends_each_earlier_stages_mean_and_std():
    """`stage_pooling: mean_std`: [the encoder's own pooled features, then per earlier stage
    the mean and std over positions of its output], read here by hooks on timm's stages."""
    wrapped = create_encoder(
        EncoderSettings(
            timm_name="swin_tiny_patch4_window7_224", kwargs=TINY_SWIN, stage_pooling="mean_std"
        ),  # fmt: skip
        HW,
    ).eval()
    inner, seen = wrapped.encoder, []
    for stage in inner.layers[:-1]:
        stage.register_forward_hook(lambda _m, _i, out: seen.append(out))  # NHWC
    x = torch.rand(3, 3, *HW)
    with torch.no_grad():
        out = wrapped(x)
        own = inner(x)
    seen = seen[len(inner.layers) - 1 :]  # the hooks also fired for inner(x): keep one pass
    expected = [own] + [t for s in seen for t in (s.mean(dim=(1, 2)), s.flatten(1, 2).std(dim=1))]
    assert (
        wrapped.num_features == out.shape[1] == 24 * (8 + 2 * (1 + 2 + 4))
    )  # last stage 8 x 24 wide
    torch.testing.assert_close(out, torch.cat(expected, dim=1), rtol=1e-5, atol=1e-6)


def images_of_two_brightness_levels(count: int) -> TensorDataset:
    generator = torch.Generator().manual_seed(1)
    labels = torch.arange(count) % 2
    base = torch.where(labels == 1, 150, 60).view(-1, 1, 1, 1)
    noise = torch.randint(-40, 41, (count, 3, *HW), generator=generator)
    return TensorDataset((base + noise).clamp(0, 255).to(torch.uint8), labels)


def test_refit_recovers_a_level_the_collapsed_head_never_predicts():
    """A head that predicts one level only (its last bias pushed, as a head trained on
    features that separated the level too late ends) is replaced by one fitted on the frozen
    features: it reads both levels of its training images, the encoder is untouched, and
    its input standardisation is the training features' mean and std (mirrors included)."""
    net = module(refit_epochs=5)
    assert isinstance(net.head[0], Standardise)
    with torch.no_grad():
        net.head[-1].bias.copy_(torch.tensor([50.0, -50.0]))
    data = images_of_two_brightness_levels(64)
    loader = DataLoader(
        data, batch_size=16, shuffle=True, generator=torch.Generator().manual_seed(0)
    )
    images, labels = data.tensors
    net.eval()
    assert (net(images).argmax(dim=1) == 0).all()
    encoder_before = {k: v.clone() for k, v in net.encoder.state_dict().items()}
    done = refit_head(net, loader, epochs=5, batch_size=16, seed=0)
    assert done["images"] == 128  # each image and its mirror
    with torch.no_grad():
        features = torch.cat([net.encode(images), net.encode(images.flip(-1))])
        predicted = net.mc_predict(images).raw_level
    torch.testing.assert_close(net.head[0].mean, features.mean(dim=0))
    torch.testing.assert_close(net.head[0].std, features.std(dim=0))
    assert (predicted == labels).float().mean() >= 0.9
    for key, value in net.encoder.state_dict().items():
        assert torch.equal(value, encoder_before[key]), key


def test_a_refitted_head_loads_from_its_state_dict():
    """The hyperparameters say the head has a standardisation in front (refit_epochs > 0), so
    a checkpoint's statistics load into a module built from them."""
    net = module(refit_epochs=2)
    net.head[0].set(torch.randn(10, net.head[0].in_features) * 3 + 1)
    again = module(refit_epochs=2)
    again.load_state_dict(net.state_dict(), strict=True)
    torch.testing.assert_close(again.head[0].std, net.head[0].std)
    assert not isinstance(module().head[0], Standardise)  # the paper's head by default


def test_a_checkpoint_from_before_stage_pooling_loads_as_the_papers_encoder():
    """Hyperparameters saved before `stage_pooling` existed (no such key) describe the paper's
    encoder, whatever the option's default is now: its weights load strictly into it."""
    old = module(stage_pooling="none")
    hyper = dict(old.hparams)
    hyper["encoder"] = {k: v for k, v in hyper["encoder"].items() if k != "stage_pooling"}
    again = DifficultyClassifier(**hyper)
    assert not isinstance(again.encoder, StagePooledEncoder)
    again.load_state_dict(old.state_dict(), strict=True)
    assert EncoderSettings().stage_pooling == "mean_std"  # unlike today's default
