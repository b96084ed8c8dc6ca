"""The ImageNet EfficientNet-lite0 weights load into the 2D-Stage's backbone by a tested key map."""

from __future__ import annotations

import pytest
import torch

from gaitlab.errors import DatasetError
from gaitlab.train.models import Pose2D, Pose2DConfig
from gaitlab.train.pretrained import (
    lite0_key_map,
    load_imagenet_backbone,
    pretrained_path,
)


def test_every_backbone_tensor_comes_from_the_checkpoint() -> None:
    model = Pose2D(Pose2DConfig())
    checkpoint = torch.load(pretrained_path(), map_location="cpu", weights_only=False)
    mapping = lite0_key_map(model.backbone)
    backbone_keys = set(model.backbone.state_dict())
    assert backbone_keys - set(mapping) == {"stem.0.weight"}  # the stem is adapted, not copied
    assert len(set(mapping.values())) == len(mapping)  # no checkpoint tensor used twice
    assert load_imagenet_backbone(model.backbone) == len(backbone_keys)
    state = model.backbone.state_dict()
    # the last block kept (stride 16, 112 channels) is the checkpoint's block 10
    torch.testing.assert_close(state["stages.4.2.body.2.0.weight"],
                               checkpoint["_blocks.10._project_conv.weight"])
    torch.testing.assert_close(state["stages.0.0.body.0.0.weight"],
                               checkpoint["_blocks.0._depthwise_conv.weight"])
    # gray and depth each get half the RGB-summed stem filter
    stem = 0.5 * checkpoint["_conv_stem.weight"].sum(dim=1)
    torch.testing.assert_close(state["stem.0.weight"][:, 0], stem)
    torch.testing.assert_close(state["stem.0.weight"][:, 1], stem)


def test_a_gray_image_gets_the_pretrained_stem_response() -> None:
    model = Pose2D(Pose2DConfig())
    load_imagenet_backbone(model.backbone)
    checkpoint = torch.load(pretrained_path(), map_location="cpu", weights_only=False)
    gray = torch.rand(1, 1, 32, 32)
    ours = torch.nn.functional.conv2d(gray.repeat(1, 2, 1, 1), model.backbone.stem[0].weight,
                                      stride=2, padding=1)
    theirs = torch.nn.functional.conv2d(gray.repeat(1, 3, 1, 1), checkpoint["_conv_stem.weight"],
                                        stride=2, padding=1)
    torch.testing.assert_close(ours, theirs, rtol=1e-4, atol=1e-5)


def test_a_narrow_backbone_is_refused_by_name() -> None:
    with pytest.raises(DatasetError, match="pretrained weights fit lite0 only"):
        load_imagenet_backbone(Pose2D(Pose2DConfig(width=0.5, depth=0.5)).backbone)
