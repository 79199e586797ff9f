"""The classifier's LightningModule: timm encoders by config, local weights, MC dropout."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from enead.classifier.model import DifficultyClassifier, EncoderSettings, create_encoder

TINY_SWIN = {"embed_dim": 24, "depths": [1, 1, 1, 1], "num_heads": [1, 1, 1, 1]}
HW = (64, 96)


def module(**encoder) -> DifficultyClassifier:
    settings = {"name": "swin_t", "timm_name": "swin_tiny_patch4_window7_224", "kwargs": TINY_SWIN}
    settings.update(encoder)
    return DifficultyClassifier(
        settings,
        {"hidden": [256, 128, 64], "dropout": 0.5},
        {"passes": 10, "threshold": 0.02},
        {"lr": 1e-3, "weight_decay": 0.05, "warmup_epochs": 1.0, "label_smoothing": 0.0},
        levels=4,
        image_hw=HW,
        mean=(0.5, 0.5, 0.5),
        std=(0.25, 0.25, 0.25),
    )


def test_head_is_three_linear_layers_with_dropout_then_the_levels():
    head = module().head
    linears = [m for m in head if isinstance(m, torch.nn.Linear)]
    assert [m.out_features for m in linears] == [256, 128, 64, 4]
    assert [m.p for m in head if isinstance(m, torch.nn.Dropout)] == [0.5, 0.5, 0.5]


def test_mc_predict_encodes_once_and_runs_the_head_t_times():
    net = module().eval()
    calls = {"encoder": 0, "head": 0}
    net.encoder.register_forward_hook(lambda *_: calls.__setitem__("encoder", calls["encoder"] + 1))
    net.head.register_forward_hook(lambda *_: calls.__setitem__("head", calls["head"] + 1))
    images = torch.randint(0, 256, (3, 3, *HW), dtype=torch.uint8)
    torch.manual_seed(0)
    decision = net.mc_predict(images)
    assert calls == {"encoder": 1, "head": 10}
    assert decision.uncertainty.shape == (3,) and (decision.uncertainty > 0).all()  # dropout on
    assert not any(m.training for m in net.modules())  # eval mode restored, dropout too
    # Without dropout the passes agree: u = 0 and nothing is overridden.
    for m in net.head:
        if isinstance(m, torch.nn.Dropout):
            m.p = 0.0
    calm = net.mc_predict(images)
    assert torch.all(calm.uncertainty == 0) and torch.equal(calm.level, calm.raw_level)


def test_mc_predict_gives_the_whole_model_toggled_forms_numbers_and_restores_training():
    """The loop's form toggles only the head's dropout; the reference puts the whole model in
    eval, the head's dropout in train, and back: the same masks, the same probabilities."""
    from enead.classifier.uncertainty import mc_dropout_decision

    net = module()
    images = torch.randint(0, 256, (3, 3, *HW), dtype=torch.uint8)
    for training in (False, True):
        net.train(training)
        modes = [m.training for m in net.modules()]
        torch.manual_seed(1)
        decision = net.mc_predict(images)
        assert [m.training for m in net.modules()] == modes
        torch.manual_seed(1)
        net.eval()
        with torch.no_grad():
            features = net.encode(images).float()
            for m in net.head.modules():
                if isinstance(m, torch.nn.Dropout):
                    m.train()
            reference = torch.stack([torch.softmax(net.head(features), 1) for _ in range(10)])
        net.train(training)
        expected = mc_dropout_decision(reference, 0.02)
        assert torch.equal(decision.mean_probability, expected.mean_probability)
        assert torch.equal(decision.uncertainty, expected.uncertainty)


@pytest.mark.parametrize(
    "timm_name, kwargs",
    [
        ("vit_base_patch16_224", {"embed_dim": 48, "depth": 1, "num_heads": 1}),
        ("resnet50", {"layers": [1, 1, 1, 1]}),
        ("mobilenetv2_100", {}),
    ],
)
def test_baseline_encoders_take_the_dataset_image_size(timm_name, kwargs):
    encoder = create_encoder(EncoderSettings(timm_name=timm_name, kwargs=kwargs), HW)
    features = encoder(torch.zeros(2, 3, *HW))
    assert features.shape == (2, encoder.num_features)


@pytest.mark.parametrize("timm_name", ["swin_tiny_patch4_window7_224", "resnet50"])
def test_head_takes_the_width_of_timms_catavgmax_pooling(timm_name):
    """timm's global_pool=catavgmax concatenates average and max pooling: the head's input is
    twice num_features (a head sized by num_features alone fails on the first batch)."""
    kwargs = dict(TINY_SWIN) if timm_name.startswith("swin") else {"layers": [1, 1, 1, 1]}
    net = module(timm_name=timm_name, kwargs={**kwargs, "global_pool": "catavgmax"})
    assert net.head[0].in_features == 2 * net.encoder.num_features
    logits = net(torch.randint(0, 256, (2, 3, *HW), dtype=torch.uint8))
    assert logits.shape == (2, 4)


def test_local_pretrained_file_is_loaded(tmp_path):
    """A timm checkpoint (the timm model's own state dict) loads into the timm encoder, which
    stage pooling (the default) then wraps."""
    source = create_encoder(EncoderSettings(kwargs=TINY_SWIN, stage_pooling="none"), HW)
    path = tmp_path / "swin_tiny_local.pth"
    torch.save(source.state_dict(), path)
    loaded = create_encoder(EncoderSettings(kwargs=TINY_SWIN, pretrained_file=str(path)), HW)
    for key, value in source.state_dict().items():
        assert torch.equal(loaded.encoder.state_dict()[key], value), key
    fresh = create_encoder(EncoderSettings(kwargs=TINY_SWIN, stage_pooling="none"), HW)
    assert not torch.equal(
        fresh.state_dict()["patch_embed.proj.weight"],
        source.state_dict()["patch_embed.proj.weight"],
    )
    with pytest.raises(FileNotFoundError, match="no such file"):
        create_encoder(EncoderSettings(pretrained_file=str(tmp_path / "nope.pth")), HW)


def test_hflip_mirrors_training_images_only():
    """hflip = 1 trains on the mirrored image (same loss as feeding it mirrored by hand);
    validation and test never mirror. Dropout is off (eval) so the losses are comparable."""
    net = module().eval()
    net.log = lambda *args, **kwargs: None  # no trainer attached
    images = torch.randint(0, 256, (3, 3, *HW), dtype=torch.uint8)
    target = torch.tensor([0, 1, 3])

    def loss(batch_images, stage):
        with torch.no_grad():
            return net._step((batch_images, target), stage).item()

    plain, mirrored_by_hand = loss(images, "train"), loss(images.flip(-1), "train")
    net.hparams.optim["hflip"] = 1.0
    assert loss(images, "train") == pytest.approx(mirrored_by_hand)
    assert loss(images, "val") == pytest.approx(plain)
    assert plain != pytest.approx(mirrored_by_hand)


def test_balanced_class_weights_are_sklearns_and_weigh_the_loss():
    """`optim.class_weights: balanced`: n / (k n_j) (sklearn's compute_class_weight
    'balanced'), and the loss is torch's weighted cross-entropy: sum w_y l / sum w_y."""
    from sklearn.utils.class_weight import compute_class_weight

    from enead.classifier.model import balanced_class_weights

    labels = torch.tensor([0] * 55 + [1] * 9 + [2] * 11 + [3] * 25)
    weights = balanced_class_weights(labels, 4)
    expected = compute_class_weight("balanced", classes=np.arange(4), y=labels.numpy())
    assert weights == pytest.approx(expected.tolist(), rel=1e-12)
    with pytest.raises(ValueError, match=r"no training image at level\(s\) \[3\]"):
        balanced_class_weights(torch.tensor([0, 1, 3]), 4)
    plain, weighted = module().eval(), module().eval()
    weighted.load_state_dict(plain.state_dict())
    weighted.class_weight = torch.tensor(weights, dtype=torch.float32)
    for net in (plain, weighted):
        net.log = lambda *args, **kwargs: None
    images = torch.randint(0, 256, (4, 3, *HW), dtype=torch.uint8)
    target = torch.tensor([0, 1, 2, 3])
    with torch.no_grad():
        logits = plain(images)
        each = torch.nn.functional.cross_entropy(logits, target, reduction="none")
        w = weighted.class_weight[target]
        assert weighted._step((images, target), "val").item() == pytest.approx(
            float((w * each).sum() / w.sum()), rel=1e-5
        )
        assert plain._step((images, target), "val").item() == pytest.approx(float(each.mean()))


@pytest.mark.parametrize("config", ["swin_t", "vit", "mobilenet", "resnet50"])
def test_every_shipped_encoder_feeds_the_head_its_stage_pooled_features(config):
    """Each conf/classifier/encoder file as shipped (stage pooling on, at its CI size): the
    head takes exactly the width the encoder gives, and the earlier stages add 2 x their
    channels (timm's feature_info) to the pooled features."""
    from omegaconf import OmegaConf

    from enead.config import config_dir

    file = config_dir() / "classifier" / "encoder" / f"{config}.yaml"
    shipped = OmegaConf.to_container(OmegaConf.load(file))
    shipped["kwargs"] = {**shipped["kwargs"], **shipped["tiny_kwargs"]}
    net = module(**shipped)
    inner = net.encoder.encoder
    earlier = sum(stage["num_chs"] for stage in inner.feature_info[:-1])
    assert net.head[0].in_features == inner.num_features + 2 * earlier
    logits = net(torch.randint(0, 256, (2, 3, *HW), dtype=torch.uint8))
    assert logits.shape == (2, 4)
