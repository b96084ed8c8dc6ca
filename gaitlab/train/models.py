"""The two pose networks of Palermo et al., written in plain PyTorch.

- :class:`Pose2D` — the 2D-Stage: an EfficientNet-lite0 backbone (Tan & Le 2019, the "lite"
  variant: no squeeze-excitation, ReLU6, fixed stem) cut after its first four resolution levels
  (stride 2 … 16), ASPP on the stride-16 features (Chen et al. 2018), two decoder branches with
  skip connections producing 17 keypoint and 16 connection heatmaps at half resolution, output
  biases initialised as in the focal-loss paper (Lin et al. 2017), a shallow refine module fed by
  both heatmap sets and the 2× down-sampled input, bilinear up-sampling and soft-argmax
  (Sun et al. 2018) giving (u, v) and a confidence per keypoint.
- :class:`Lifter3D` — the 3D-Stage: the residual MLP of Martinez et al. (2017) with 256 units,
  BN, ReLU and dropout, from the lifter features of :mod:`gaitlab.pose.keypoints` to 17 × 3 in
  the posture camera's frame; by default its output is a residual added to each keypoint's
  back-projection (the paper's "Projection Residual"), so the measured geometry carries the
  motion and the network only corrects it.
- :class:`TemporalLifter3D` — the temporal 3D-Stage: the same features over a window of frame
  sets (:mod:`gaitlab.pose.temporal`) through dilated 1D convolutions (Pavllo et al. 2019:
  kernel 3, dilations 1, 3, 9 …, so a window of 3^L frame sets shrinks to one), then the same
  residual blocks and output, added to the middle frame set's back-projection.

The backbone starts from random initialisation or from ImageNet weights loaded by
:mod:`gaitlab.train.pretrained`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn

from gaitlab.pose.keypoints import LIFTER_DEPTH_MISSING, LIFTER_FEATURES, LIFTER_XYZ, RIG_FEATURES
from gaitlab.skeleton import N_POSE_CONNECTIONS, N_POSE_KEYPOINTS
from gaitlab.train.dataset import TRAIN_RATE_HZ

FOCAL_PRIOR = 0.01
"""Prior probability of a heatmap pixel being on, for the output-bias initialisation."""

# EfficientNet-lite0 stages up to stride 16: (expansion, kernel, stride, channels, repeats).
LITE0_STAGES: tuple[tuple[int, int, int, int, int], ...] = (
    (1, 3, 1, 16, 1),  # stride 2
    (6, 3, 2, 24, 2),  # stride 4
    (6, 5, 2, 40, 2),  # stride 8
    (6, 3, 2, 80, 3),  # stride 16
    (6, 5, 1, 112, 3),  # stride 16
)


def _round_channels(channels: float, divisor: int = 8) -> int:
    out = max(divisor, int(channels + divisor / 2) // divisor * divisor)
    return out + divisor if out < 0.9 * channels else out


@dataclass(frozen=True)
class Pose2DConfig:
    """Size of the 2D-Stage.

    Attributes
    ----------
    width : float
        Width multiplier of the backbone (1.0 = EfficientNet-lite0).
    depth : float
        Multiplier of the number of blocks per stage (1.0 = lite0).
    aspp_channels, decoder_channels, refine_channels : int
    spatial_dropout : float
        Dropout2d probability in the decoder and refine module (paper: 0.2).
    upsample_heatmaps : bool
        Up-sample the refined heatmaps bilinearly to the input size before the soft-argmax, as
        the paper does. Off by default: the soft-argmax is then taken on the half-resolution
        map and its coordinates scaled to input pixels (``u = 2 u_half + 0.5``). The expectation
        is sub-pixel either way; the up-sampling and the 4× larger softmax add markedly to the
        2D-Stage's CPU latency (benchmarks/bench_pose.py; measured: docs/measurements.md).
    """

    width: float = 1.0
    depth: float = 1.0
    aspp_channels: int = 96
    decoder_channels: int = 32
    refine_channels: int = 32
    spatial_dropout: float = 0.2
    upsample_heatmaps: bool = False

    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready parameters."""
        return asdict(self)


def _conv_bn(
    cin: int, cout: int, k: int, *, stride: int = 1, groups: int = 1, dil: int = 1, act: bool = True
) -> nn.Sequential:
    layers: list[nn.Module] = [
        nn.Conv2d(
            cin,
            cout,
            k,
            stride=stride,
            padding=dil * (k // 2),
            dilation=dil,
            groups=groups,
            bias=False,
        ),
        nn.BatchNorm2d(cout),
    ]
    if act:
        layers.append(nn.ReLU6(inplace=True))
    return nn.Sequential(*layers)


class MBConv(nn.Module):
    """Inverted residual block of EfficientNet-lite (no squeeze-excitation, ReLU6)."""

    def __init__(self, cin: int, cout: int, *, expand: int, kernel: int, stride: int) -> None:
        super().__init__()
        mid = cin * expand
        layers: list[nn.Module] = []
        if expand != 1:
            layers.append(_conv_bn(cin, mid, 1))
        layers.append(_conv_bn(mid, mid, kernel, stride=stride, groups=mid))
        layers.append(_conv_bn(mid, cout, 1, act=False))
        self.body = nn.Sequential(*layers)
        self.residual = stride == 1 and cin == cout

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Run the module."""
        y = self.body(x)
        return x + y if self.residual else y


class Backbone(nn.Module):
    """EfficientNet-lite0 up to stride 16; returns the features at strides 2, 4, 8 and 16."""

    def __init__(self, *, in_channels: int, width: float, depth: float) -> None:
        super().__init__()
        self.stem = _conv_bn(in_channels, 32, 3, stride=2)  # lite: stem width is fixed
        cin = 32
        stages: list[nn.Sequential] = []
        self.out_channels: list[int] = []
        for expand, kernel, stride, channels, repeats in LITE0_STAGES:
            cout = _round_channels(channels * width)
            n = max(1, math.ceil(repeats * depth))
            blocks = []
            for i in range(n):
                blocks.append(
                    MBConv(cin, cout, expand=expand, kernel=kernel, stride=stride if i == 0 else 1)
                )
                cin = cout
            stages.append(nn.Sequential(*blocks))
            self.out_channels.append(cout)
        self.stages = nn.ModuleList(stages)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Run the module."""
        x = self.stem(x)
        feats = []
        for stage in self.stages:
            x = stage(x)
            feats.append(x)
        # strides 2, 4, 8, 16 (the last two stages share stride 16)
        return [feats[0], feats[1], feats[2], feats[4]]

    @property
    def feature_channels(self) -> list[int]:
        """Channels of the four returned feature maps."""
        c = self.out_channels
        return [c[0], c[1], c[2], c[4]]


class ASPP(nn.Module):
    """Atrous spatial pyramid pooling with depthwise-separable atrous branches."""

    def __init__(self, cin: int, cout: int, *, rates: tuple[int, ...] = (2, 4, 6)) -> None:
        super().__init__()
        self.branches = nn.ModuleList([_conv_bn(cin, cout, 1)])
        for r in rates:
            self.branches.append(
                nn.Sequential(_conv_bn(cin, cin, 3, groups=cin, dil=r), _conv_bn(cin, cout, 1))
            )
        self.pool = _conv_bn(cin, cout, 1)
        self.project = _conv_bn(cout * (len(rates) + 2), cout, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Run the module."""
        outs = [b(x) for b in self.branches]
        pooled = self.pool(x.mean(dim=(2, 3), keepdim=True))
        outs.append(pooled.expand(-1, -1, x.shape[2], x.shape[3]))
        return self.project(torch.cat(outs, dim=1))


def _sep_block(cin: int, cout: int, dropout: float) -> nn.Sequential:
    return nn.Sequential(
        _conv_bn(cin, cin, 3, groups=cin),
        _conv_bn(cin, cout, 1),
        nn.Dropout2d(dropout),
    )


class DecoderBranch(nn.Module):
    """Up-sampling branch with skips from strides 8, 4 and 2 to heatmaps at stride 2."""

    def __init__(
        self, cin: int, skips: list[int], channels: int, n_out: int, dropout: float
    ) -> None:
        super().__init__()
        self.blocks = nn.ModuleList()
        c = cin
        for s in skips:
            self.blocks.append(_sep_block(c + s, channels, dropout))
            c = channels
        self.head = nn.Conv2d(channels, n_out, 1)
        nn.init.normal_(self.head.weight, std=0.01)
        assert self.head.bias is not None
        nn.init.constant_(self.head.bias, -math.log((1 - FOCAL_PRIOR) / FOCAL_PRIOR))

    def forward(self, x: torch.Tensor, skips: list[torch.Tensor]) -> torch.Tensor:
        """Run the module."""
        for block, skip in zip(self.blocks, skips, strict=True):
            # nearest: ONNX Runtime's bilinear Resize costs more than the convolutions here
            x = F.interpolate(x, size=skip.shape[2:], mode="nearest")
            x = block(torch.cat([x, skip], dim=1))
        return self.head(x)


def soft_argmax_2d(logits: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Soft-argmax of heatmap logits (N, K, H, W) → (u, v) (N, K, 2) in pixels, conf (N, K).

    The same operator as :func:`gaitlab.pose.keypoints.soft_argmax` (its numpy reference).
    """
    n, k, h, w = logits.shape
    flat = logits.reshape(n, k, h * w)
    p = torch.softmax(flat, dim=-1).reshape(n, k, h, w)
    us = torch.arange(w, dtype=logits.dtype, device=logits.device)
    vs = torch.arange(h, dtype=logits.dtype, device=logits.device)
    u = (p.sum(dim=2) * us).sum(dim=-1)
    v = (p.sum(dim=3) * vs).sum(dim=-1)
    conf = torch.sigmoid(flat.amax(dim=-1))
    return torch.stack([u, v], dim=-1), conf


class Pose2D(nn.Module):
    """The 2D-Stage: input (N, 2, H, W) → keypoints, confidences and heatmaps.

    :meth:`forward` returns a dict of logits and keypoints for the losses; :class:`Pose2DExport`
    wraps it with the four outputs of the ONNX contract.
    """

    def __init__(self, config: Pose2DConfig | None = None, *, in_channels: int = 2) -> None:
        super().__init__()
        self.config = config or Pose2DConfig()
        cfg = self.config
        self.backbone = Backbone(in_channels=in_channels, width=cfg.width, depth=cfg.depth)
        c2, c4, c8, c16 = self.backbone.feature_channels
        self.aspp = ASPP(c16, cfg.aspp_channels)
        skips = [c8, c4, c2]
        self.keypoint_branch = DecoderBranch(
            cfg.aspp_channels, skips, cfg.decoder_channels, N_POSE_KEYPOINTS, cfg.spatial_dropout
        )
        self.connection_branch = DecoderBranch(
            cfg.aspp_channels, skips, cfg.decoder_channels, N_POSE_CONNECTIONS, cfg.spatial_dropout
        )
        rc = cfg.refine_channels
        # Shallow and depthwise-separable: it runs at half the input resolution, where full
        # 3×3 convolutions would cost more than the whole backbone.
        self.refine = nn.Sequential(
            _conv_bn(N_POSE_KEYPOINTS + N_POSE_CONNECTIONS + in_channels, rc, 1),
            _conv_bn(rc, rc, 3, groups=rc),
            _conv_bn(rc, rc, 1),
            nn.Dropout2d(cfg.spatial_dropout),
            _conv_bn(rc, rc, 3, groups=rc, dil=2),
            nn.Conv2d(rc, N_POSE_KEYPOINTS, 1),
        )
        head = self.refine[-1]
        assert isinstance(head, nn.Conv2d)
        nn.init.normal_(head.weight, std=0.01)
        assert head.bias is not None
        nn.init.constant_(head.bias, -math.log((1 - FOCAL_PRIOR) / FOCAL_PRIOR))

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """Run the module."""
        f2, f4, f8, f16 = self.backbone(x)
        bottleneck = self.aspp(f16)
        kp = self.keypoint_branch(bottleneck, [f8, f4, f2])
        conn = self.connection_branch(bottleneck, [f8, f4, f2])
        small = F.avg_pool2d(x, 2)
        refined = self.refine(torch.cat([torch.sigmoid(kp), torch.sigmoid(conn), small], dim=1))
        if self.config.upsample_heatmaps:
            up = F.interpolate(refined, size=x.shape[2:], mode="bilinear", align_corners=False)
            uv, conf = soft_argmax_2d(up)
        else:
            uv_half, conf = soft_argmax_2d(refined)
            uv = 2.0 * uv_half + 0.5  # half-resolution pixel centres → input pixels
        return {
            "keypoint_logits": kp,
            "connection_logits": conn,
            "refined_logits": refined,
            "uv": uv,
            "conf": conf,
        }


class Pose2DExport(nn.Module):
    """The ONNX face of :class:`Pose2D`: uv, confidence, keypoint and connection heatmaps."""

    def __init__(self, model: Pose2D) -> None:
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Run the module."""
        out = self.model(x)
        return (
            out["uv"],
            out["conf"],
            torch.sigmoid(out["refined_logits"]),
            torch.sigmoid(out["connection_logits"]),
        )


@dataclass(frozen=True)
class Lifter3DConfig:
    """Size and output of the 3D-Stage (Martinez et al. 2017 with the paper's 256 units).

    Attributes
    ----------
    hidden, blocks : int
        Units per layer and residual blocks.
    dropout : float
        Dropout after every layer. Martinez et al. use 0.5; on gaitlab's data that pulls every
        output toward the mean pose and halves the knee's range of motion (models/README.md,
        "3D-Stage v3"); none measured best.
    residual_to_projection : bool
        Add the network's output to each keypoint's back-projection (lifter features
        ``x/y/z_posture_m``) where its depth was measured; where it was not, the output is the
        keypoint itself. False gives the plain regression of the v2 models.
    window_frames : int
        Frame sets the 3D-Stage sees per output: 1 for frame by frame (:class:`Lifter3D`), or a
        power of 3 for the temporal 3D-Stage (:class:`TemporalLifter3D`).
    interval_s : float
        Time between the frame sets of a window, s (the training data's frame interval).
    rig_features : bool
        Also take each frame set's rig (:data:`gaitlab.pose.keypoints.RIG_FEATURES`, after the
        keypoints' features), so that the residual can follow the cameras' mounting.
    """

    hidden: int = 256
    blocks: int = 2
    dropout: float = 0.0
    residual_to_projection: bool = True
    window_frames: int = 1
    interval_s: float = 1.0 / TRAIN_RATE_HZ
    rig_features: bool = False

    @property
    def n_inputs(self) -> int:
        """Input features per frame set: the keypoints' (17 × 7), then the rig's if taken."""
        rig = len(RIG_FEATURES) if self.rig_features else 0
        return N_POSE_KEYPOINTS * len(LIFTER_FEATURES) + rig

    def __post_init__(self) -> None:
        levels = round(math.log(self.window_frames, 3)) if self.window_frames >= 1 else -1
        if levels < 0 or 3**levels != self.window_frames:
            raise ValueError(f"window_frames must be 1, 3, 9, 27 …, got {self.window_frames!r}")
        if not 0 < self.interval_s < math.inf:
            raise ValueError(f"interval_s must be positive, got {self.interval_s!r}")

    @property
    def temporal(self) -> bool:
        """Whether the 3D-Stage sees a window of frame sets."""
        return self.window_frames > 1

    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready parameters."""
        return asdict(self)


class _ResidualBlock(nn.Module):
    def __init__(self, hidden: int, dropout: float) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Linear(hidden, hidden),
            nn.BatchNorm1d(hidden),
            nn.ReLU(inplace=True),
            nn.Dropout(dropout),
            nn.Linear(hidden, hidden),
            nn.BatchNorm1d(hidden),
            nn.ReLU(inplace=True),
            nn.Dropout(dropout),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Run the module."""
        return x + self.body(x)


class Lifter3D(nn.Module):
    """The 3D-Stage: lifter features (N, 17 × 7) → keypoints (N, 17, 3) in metres."""

    def __init__(self, config: Lifter3DConfig | None = None) -> None:
        super().__init__()
        self.config = config or Lifter3DConfig()
        cfg = self.config
        self.inp = nn.Sequential(
            nn.Linear(cfg.n_inputs, cfg.hidden),
            nn.BatchNorm1d(cfg.hidden),
            nn.ReLU(inplace=True),
            nn.Dropout(cfg.dropout),
        )
        self.blocks = nn.Sequential(
            *[_ResidualBlock(cfg.hidden, cfg.dropout) for _ in range(cfg.blocks)]
        )
        self.out = nn.Linear(cfg.hidden, N_POSE_KEYPOINTS * 3)

    def anchor(self, x: torch.Tensor) -> torch.Tensor:
        """What the output is added to, (N, 17, 3) m.

        The back-projection where depth was measured (zero elsewhere), or zero everywhere
        without ``residual_to_projection``.
        """
        return _anchor(x.reshape(x.shape[0], -1), self.config.residual_to_projection)

    def start_output_at_mean(self, features: torch.Tensor, targets_m: torch.Tensor) -> None:
        """Start the output bias at the training set's mean residual, for faster training.

        The mean pose for the plain regression; NaN targets are ignored.
        """
        with torch.no_grad():
            self.out.bias.copy_(torch.nanmean(targets_m - self.anchor(features), dim=0).reshape(-1))
            self.out.weight.mul_(0.1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Run the module."""
        y = self.out(self.blocks(self.inp(x)))
        return y.reshape(x.shape[0], N_POSE_KEYPOINTS, 3) + self.anchor(x)


def _anchor(frame_features: torch.Tensor, residual: bool) -> torch.Tensor:
    """(N, 17, 3): the back-projections in one frame set's features (N, 17 × 7 [+ rig]), or 0."""
    n_kp_feat = N_POSE_KEYPOINTS * len(LIFTER_FEATURES)
    f = frame_features[:, :n_kp_feat].reshape(-1, N_POSE_KEYPOINTS, len(LIFTER_FEATURES))
    if not residual:
        return torch.zeros_like(f[..., LIFTER_XYZ])
    return f[..., LIFTER_XYZ] * (1.0 - f[..., LIFTER_DEPTH_MISSING : LIFTER_DEPTH_MISSING + 1])


class _TemporalBlock(nn.Module):
    """A dilated convolution (kernel 3) and a pointwise one, with the centre-cropped input added."""

    def __init__(self, hidden: int, dilation: int, dropout: float) -> None:
        super().__init__()
        self.dilation = dilation
        self.body = nn.Sequential(
            nn.Conv1d(hidden, hidden, 3, dilation=dilation, bias=False),
            nn.BatchNorm1d(hidden),
            nn.ReLU(inplace=True),
            nn.Dropout(dropout),
            nn.Conv1d(hidden, hidden, 1, bias=False),
            nn.BatchNorm1d(hidden),
            nn.ReLU(inplace=True),
            nn.Dropout(dropout),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Run the module: (N, C, T) → (N, C, T − 2 · dilation)."""
        d = self.dilation
        return x[:, :, d:-d] + self.body(x)


class TemporalLifter3D(nn.Module):
    """The temporal 3D-Stage: windows (N, T, 17 × 7) → keypoints (N, 17, 3) of the middle, m."""

    def __init__(self, config: Lifter3DConfig) -> None:
        super().__init__()
        if not config.temporal:
            raise ValueError("TemporalLifter3D needs window_frames > 1 (Lifter3D: frame by frame)")
        self.config = config
        cfg = config
        levels = round(math.log(cfg.window_frames, 3))
        self.expand = nn.Sequential(
            nn.Conv1d(cfg.n_inputs, cfg.hidden, 3, bias=False),
            nn.BatchNorm1d(cfg.hidden),
            nn.ReLU(inplace=True),
            nn.Dropout(cfg.dropout),
        )
        self.temporal_blocks = nn.Sequential(
            *[_TemporalBlock(cfg.hidden, 3**level, cfg.dropout) for level in range(1, levels)]
        )
        self.blocks = nn.Sequential(
            *[_ResidualBlock(cfg.hidden, cfg.dropout) for _ in range(cfg.blocks)]
        )
        self.out = nn.Linear(cfg.hidden, N_POSE_KEYPOINTS * 3)

    def anchor(self, x: torch.Tensor) -> torch.Tensor:
        """What the output is added to: the middle frame set's back-projections, (N, 17, 3) m."""
        return _anchor(x[:, self.config.window_frames // 2], self.config.residual_to_projection)

    def start_output_at_mean(self, windows: torch.Tensor, targets_m: torch.Tensor) -> None:
        """Start the output bias at the training set's mean residual (as :class:`Lifter3D`)."""
        with torch.no_grad():
            self.out.bias.copy_(torch.nanmean(targets_m - self.anchor(windows), dim=0).reshape(-1))
            self.out.weight.mul_(0.1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Run the module on windows (N, T, 17 × 7)."""
        h = self.temporal_blocks(self.expand(x.transpose(1, 2)))
        y = self.out(self.blocks(h.reshape(h.shape[0], -1)))
        return y.reshape(x.shape[0], N_POSE_KEYPOINTS, 3) + self.anchor(x)


def build_lifter(config: Lifter3DConfig) -> Lifter3D | TemporalLifter3D:
    """The 3D-Stage its configuration asks for: frame by frame, or over a window."""
    return TemporalLifter3D(config) if config.temporal else Lifter3D(config)


def parameter_count(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
