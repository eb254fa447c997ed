"""C-TE, the convolutional temporal encoder of Bütepage et al. (CVPR 2017, "Deep representation
learning for human motion prediction and classification"), as the HO-GCN paper (§V) uses it
for human–object prediction: the human joints and the object keypoints go in together, the
future joints and the object's pose change come out.

    human (N, 3, 10, 21) ─┐
                          ├─ concat nodes, velocities ─ (N, 198, 10): every coordinate and its
    keypoints (N, 3, 10, 12)                │             velocity a channel
                 batch norm, input dropout ─ Conv1d along time ×2 ─ flatten ─ FC ─ FC (bottleneck)
                                                                                  │
                                         decoder: FC ─ FC ─ (N, 10, 63 + 6 + 1) ──┘
                                                   │
        human = frame-K pose + residual (N, 10, 21, 3) · delta (N, 10, 6) · moving_logit (N, 10)

The convolutions run along time only, with all 3·(21 + 12) coordinates (and their velocities)
as channels, so each filter sees the whole body and the object over a few frames: a temporal
pattern of all joints at once, not of one joint.

Future joints are residuals added to the last observed pose (frame K): a network that outputs
zero predicts "stand still", and the output layer is initialised small so that training starts
near that baseline.

Departures from the paper:
- Bütepage et al. predict human poses only; here the decoder also outputs the object's Δ and
  moving logit, as the HO-GCN paper's comparison needs. The object enters as its 12 keypoints,
  concatenated with the joints, in the canonical frame of `model.canonical`.
- Their input is a longer window of motion capture at a higher frame rate; here it is the
  paper's 10 frames at 10 Hz, so two small temporal convolutions (kernel 3) cover it.
- Layer widths, activations (ELU), the input-dropout rate and the residual parametrisation
  of the joints are this project's choices, sized to train on two CPU cores; the original
  layers are wider.
- The loss (the HO-GCN paper's, shared by all learned methods) lives in the training loop.
- `descriptor` and `category` are accepted and ignored: neither paper gives C-TE the
  object's dynamic descriptors.
- The inputs are the graph networks': each coordinate and its frame-to-frame velocity
  (`velocity_inputs`), each standardised by a batch norm over windows and frames
  (`input_norm`); the HO-GCN paper does not say what it gave C-TE beyond the joints and
  keypoints. Both are on by default: with raw positions C-TE was 6 mm worse on the object
  (README, "Results"); `--set input_norm=false --set velocity_inputs=false` trains it so.

Shape:
    human        (N, 3, T_obs, V_h)   canonical frame, metres; T_obs = 10, V_h = 21
    keypoints    (N, 3, T_obs, V_o)   V_o = 12
    descriptor   (N, 360)             ignored
    category     (N,)                 ignored
    → human        (N, T_fut, V_h, 3) T_fut = 10, frames K+1 … K+10
      delta        (N, T_fut, 6)      relative to frame K: translation (m), rotation vector (rad)
      moving_logit (N, T_fut)
"""

from dataclasses import dataclass

import torch
from torch import nn

from model.inputs import flag, velocity


@dataclass(frozen=True)
class CTEConfig:
    n_joints: int = 21
    n_keypoints: int = 12
    n_observed: int = 10
    n_future: int = 10
    # Channels of the temporal convolutions; the first sees all 99 coordinates at once.
    conv_channels: tuple[int, ...] = (64, 32)
    kernel_size: int = 3  # 0.3 s at 10 Hz
    hidden: int = 256
    bottleneck: int = 128
    # Dropout on the input coordinates: a denoising regulariser for a dataset of a few
    # thousand windows.
    input_dropout: float = 0.1
    # Initial scale of the output layer: predictions start near "stand still".
    output_init_scale: float = 0.1
    # Each input channel (the 99 coordinates, and their velocities) standardised by a batch norm
    # over windows and frames before the first layer, as the graph networks' `input_norm` does
    # (README, "Results").
    input_norm: bool = True
    # Each coordinate's frame-to-frame velocity as a channel beside it (198 in all), as the graph
    # networks take velocities beside positions.
    velocity_inputs: bool = True

    def __post_init__(self) -> None:
        # A configuration read back from JSON carries a list here.
        object.__setattr__(self, "conv_channels", tuple(self.conv_channels))
        for name in ("input_norm", "velocity_inputs"):
            object.__setattr__(self, name, flag(f"CTEConfig.{name}", getattr(self, name)))
        for name in ("n_joints", "n_keypoints", "n_observed", "n_future", "hidden", "bottleneck"):
            if getattr(self, name) < 1:
                raise ValueError(f"CTEConfig.{name} must be positive, got {getattr(self, name)}")
        if not self.conv_channels or min(self.conv_channels) < 1:
            raise ValueError(
                f"CTEConfig.conv_channels must be positive widths, got {self.conv_channels}"
            )
        if self.kernel_size < 1 or self.kernel_size % 2 == 0:
            raise ValueError(
                f"CTEConfig.kernel_size must be odd (same-length padding), got {self.kernel_size}"
            )
        if not 0.0 <= self.input_dropout < 1.0:
            raise ValueError(
                f"CTEConfig.input_dropout must lie in [0, 1), got {self.input_dropout}"
            )
        if self.output_init_scale <= 0.0:
            raise ValueError(
                f"CTEConfig.output_init_scale must be positive, got {self.output_init_scale}"
            )


class CTE(nn.Module):
    def __init__(self, config: CTEConfig) -> None:
        super().__init__()
        self.config = c = config
        in_channels = (6 if c.velocity_inputs else 3) * (c.n_joints + c.n_keypoints)
        self.input_norm = nn.BatchNorm1d(in_channels) if c.input_norm else None
        convs: list[nn.Module] = [nn.Dropout(c.input_dropout)]
        width = in_channels
        for out in c.conv_channels:
            convs += [nn.Conv1d(width, out, c.kernel_size, padding=c.kernel_size // 2), nn.ELU()]
            width = out
        self.encoder_conv = nn.Sequential(*convs)
        self.encoder_fc = nn.Sequential(
            nn.Linear(width * c.n_observed, c.hidden),
            nn.ELU(),
            nn.Linear(c.hidden, c.bottleneck),
            nn.ELU(),
        )
        # Per future frame: joint residuals (3·V_h), Δ (6), moving logit (1).
        self.frame_out = 3 * c.n_joints + 6 + 1
        self.decoder = nn.Sequential(
            nn.Linear(c.bottleneck, c.hidden),
            nn.ELU(),
            nn.Linear(c.hidden, c.n_future * self.frame_out),
        )
        with torch.no_grad():
            last = self.decoder[-1]
            last.weight.mul_(c.output_init_scale)
            last.bias.zero_()

    def forward(
        self,
        human: torch.Tensor,
        keypoints: torch.Tensor,
        descriptor: torch.Tensor | None = None,
        category: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        c = self.config
        N, _, T, V = human.shape
        assert human.shape[1:] == (3, c.n_observed, c.n_joints), human.shape
        assert keypoints.shape == (N, 3, c.n_observed, c.n_keypoints), keypoints.shape
        del descriptor, category  # not given to C-TE in the paper

        x = torch.cat([human, keypoints], dim=3)  # (N, 3, T, V_h + V_o)
        if c.velocity_inputs:
            x = torch.cat([x, velocity(x, 2)], 1)  # (N, 6, T, V_h + V_o)
        x = x.permute(0, 1, 3, 2).reshape(
            N, -1, T
        )  # (N, 3·(V_h + V_o), T): coordinates as channels
        if self.input_norm is not None:
            x = self.input_norm(x)
        z = self.encoder_conv(x)  # (N, C_conv, T)
        z = self.encoder_fc(z.flatten(1))  # (N, bottleneck)
        out = self.decoder(z).view(N, c.n_future, self.frame_out)  # (N, T_fut, 3·V_h + 7)

        pose_K = human[:, :, -1].transpose(1, 2)  # (N, V_h, 3)
        residual = out[..., : 3 * V].reshape(N, c.n_future, V, 3)
        return {
            "human": pose_K[:, None] + residual,  # (N, T_fut, V_h, 3)
            "delta": out[..., 3 * V : 3 * V + 6],  # (N, T_fut, 6)
            "moving_logit": out[..., -1],  # (N, T_fut)
        }
