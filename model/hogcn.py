"""HO-GCN (Wan et al. 2022, §III-C, Fig. 4), its ablations "w/o Desc" and BaseGCN, and the
one-hot control, in one module.

    human (N,3,10,21) ──► human branch: STGConv ×2 on H ────────────────┐
    keypoints, offsets to both hands, U (broadcast) ─► object encoder ──┤ concat nodes
                                                                        ▼
                               fusion branch: STGConv ×2 on H+O (N, C, 10, 33)
                  ┌──────────────────────┬──────────────────────┴────────────────┐
       human head: STGConv on H+O,   weighted pooling:                   ST fusion:
       C → 10 channels, FC → poses   conv to D = 360 → w;  w ⊙ U         pool T, pool V, FC
                                                  └────────── concat ────────┘
                                                       FC → 10 × (Δ 6, c 1)

Variants (`Variant`): HOGCN as above; NODESC drops U from the object encoder and weights the
frame-K keypoints (36 values) in the pooling instead (§V); it still knows the category through
graph H+O, whose keypoint links are the category's conceptual model's; BASEGCN sees the human alone, on H,
with no object branch or pooling (§V); ONEHOT replaces U by a one-hot category code of U's size
(D entries, each category a block of D/6 ones, standardised as U is), so that the pooling and
the head see as many values as HOGCN's and a gain of HOGCN over it is the physics in U, not
the category.

Shape: inputs in the canonical frame (model.canonical), metres; the internal layout is
(N, C, T, V), node-major (N, V, T, C) for the graph convolutions in PyTorch (the same function,
cheaper on a CPU, to differentiate most) and channels-first in the ONNX export. Outputs:
human (N, 10, 21, 3), delta (N, 10, 6), moving_logit (N, 10).
"""

from dataclasses import dataclass
from enum import StrEnum
from itertools import pairwise

import numpy as np
import torch
from torch import nn

from capture.objects import NUM_KEYPOINTS, Category
from capture.skeleton import LEFT_HAND, RIGHT_HAND
from model.graph import V_ALL, V_HUMAN, human_graph, human_object_graphs
from model.inputs import flag, velocity

T_IN, T_OUT, D = 10, 10, 360


class Variant(StrEnum):
    HOGCN = "hogcn"
    NODESC = "hogcn-nodesc"
    BASEGCN = "basegcn"
    ONEHOT = "hogcn-onehot"


@dataclass(frozen=True)
class HOGCNConfig:
    variant: Variant = Variant.HOGCN
    # Widths sized for two CPU cores (README, "Speed"): the paper gives none. At 32 channels the
    # fusion branch and the head run HO-GCN at about 5,000 windows/s and train it to early
    # stopping in under 15 minutes; 48 was as accurate within the seeds' spread, and slower.
    human_channels: int = 32  # human branch width
    object_channels: int = 32  # object encoder width (same as human: the fusion concatenates nodes)
    fusion_channels: int = 32  # fusion branch width
    fusion_blocks: int = 2
    head_channels: int = 32  # human head width
    fused_features: int = 256  # ST fusion output
    dropout: float = 0.1  # in the fully connected layers
    # The object's translation as a correction to constant velocity (the centroid's last
    # observed step, repeated) rather than from zero; not in the paper (README, "Results").
    velocity_residual: bool = False
    # Each input channel of each node standardised by a batch norm before the first layers, as
    # ST-GCN's input normalisation does; without it a velocity (metres a frame, ~0.04) enters
    # beside positions of ~1 m and the object's own motion barely counts (README, "Results").
    # Checkpoints saved before it was the default load with it off (`load_checkpoint`).
    input_norm: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "variant", Variant(self.variant))
        for name in ("velocity_residual", "input_norm"):
            object.__setattr__(self, name, flag(f"HOGCNConfig.{name}", getattr(self, name)))
        if self.human_channels != self.object_channels:
            raise ValueError(
                f"HOGCNConfig.object_channels ({self.object_channels}) must equal human_channels "
                f"({self.human_channels}): the fusion branch concatenates their nodes"
            )
        for name in (
            "human_channels",
            "fusion_channels",
            "fusion_blocks",
            "head_channels",
            "fused_features",
        ):
            if getattr(self, name) < 1:
                raise ValueError(
                    f"HOGCNConfig.{name} must be positive, got {getattr(self, name)!r}"
                )


class STGConv(nn.Module):
    """Spatial graph convolution over the two distance partitions, then a temporal convolution,
    with a residual.

    Shape: x (N, C_in, T, V); the graph as `self_weight` (V,) or (N, V), the diagonal of
    partition 0, and `neighbours` (V, W) or (N, V, W), partition 1, shared or per sample
    (`split_partitions`) → (N, C_out, T, W).
    """

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.c_out = c_out
        self.spatial = nn.Conv2d(c_in, c_out * 2, 1)  # one C_out block per partition
        self.temporal = nn.Sequential(
            nn.BatchNorm2d(c_out),
            nn.ReLU(inplace=True),
            nn.Conv2d(c_out, c_out, (3, 1), padding=(1, 0)),
            nn.BatchNorm2d(c_out),
        )
        self.residual = (
            nn.Identity()
            if c_in == c_out
            else nn.Sequential(nn.Conv2d(c_in, c_out, 1), nn.BatchNorm2d(c_out))
        )
        self.relu = nn.ReLU(inplace=True)

    def forward(
        self, x: torch.Tensor, self_weight: torch.Tensor, neighbours: torch.Tensor
    ) -> torch.Tensor:
        # Frames and nodes are fixed for a model, the batch is not: static sizes (Python ints,
        # constants in an exported graph) and -1 for the batch spare ONNX Runtime the shape
        # arithmetic of a dynamic reshape.
        T, V, W = int(x.shape[2]), int(x.shape[3]), int(neighbours.shape[-1])
        # Σ_k Σ_v y[n,k,c,t,v] A[(n,)k,v,w]. Partition 0 is each node alone (a diagonal), so
        # its product is a scale per node; only the neighbours need a (batched) matmul: the
        # same function as the einsum over both partitions at half the graph's work.
        y = self.spatial(x).view(-1, 2, self.c_out * T, V)  # (N, 2, C_out·T, V)
        y = y[:, 0] * self_weight.unsqueeze(-2) + torch.matmul(y[:, 1], neighbours)
        y = y.view(-1, self.c_out, T, W)  # (N, C_out, T, W)
        return self.relu(self.temporal(y) + self.residual(x))

    def forward_nodes(
        self, x: torch.Tensor, self_weight: torch.Tensor, neighbours: torch.Tensor
    ) -> torch.Tensor:
        """The same function in node-major layout: x (N, V, T, C_in) → (N, W, T, C_out).

        The 1×1 convolutions become matmuls over all positions at once, and the temporal
        convolution runs on the tensor's channels-last memory: on a CPU its backward pass is
        cheaper than in (N, C, T, V) (README, "The model"). The weights are the module's own."""
        V, T, C = int(x.shape[1]), int(x.shape[2]), self.c_out
        W = int(neighbours.shape[-1])
        weight, bias = self.spatial.weight.flatten(1), self.spatial.bias
        # Partition 0's block of the 1×1 convolution, (N, V, T, C), and partition 1's, (N, V, T·C).
        own = nn.functional.linear(x, weight[:C], bias[:C])
        others = nn.functional.linear(x, weight[C:], bias[C:]).reshape(-1, V, T * C)
        scale = self_weight.view(-1, W, 1, 1)  # (1 or N, W, 1, 1)
        y = own * scale + torch.matmul(neighbours.transpose(-1, -2), others).view(-1, W, T, C)
        norm_in, _, conv, norm_out = self.temporal
        # Not in place: the normalised tensor is a view, and an in-place op on a view costs
        # autograd a copy of the whole gradient in the backward pass (CopySlices).
        y = torch.relu(_batch_norm_last(norm_in, y))
        # (N, W, T, C) is the channels-last memory of (N, C, W, T): a 1×k convolution over T.
        y = nn.functional.conv2d(
            y.permute(0, 3, 1, 2),
            conv.weight.transpose(2, 3),
            conv.bias,
            padding=(0, conv.padding[0]),
        ).permute(0, 2, 3, 1)
        y = _batch_norm_last(norm_out, y)
        if isinstance(self.residual, nn.Identity):
            skip = x
        else:
            project, norm = self.residual
            skip = _batch_norm_last(
                norm, nn.functional.linear(x, project.weight.flatten(1), project.bias)
            )
        return torch.relu_(y + skip)


def _batch_norm_last(norm: nn.BatchNorm2d, x: torch.Tensor) -> torch.Tensor:
    """`norm` applied to a tensor whose channels are its last axis, with the module's own
    statistics and their update (the same as `norm` on the channels-first tensor)."""
    momentum = 0.0 if norm.momentum is None else norm.momentum
    if norm.training and norm.track_running_stats:
        norm.num_batches_tracked.add_(1)
        if norm.momentum is None:  # a cumulative average, as nn.BatchNorm2d keeps it
            momentum = 1.0 / float(norm.num_batches_tracked)
    y = nn.functional.batch_norm(
        x.reshape(-1, x.shape[-1]),
        norm.running_mean,
        norm.running_var,
        norm.weight,
        norm.bias,
        norm.training or (norm.running_mean is None and norm.running_var is None),
        momentum,
        norm.eps,
    )
    return y.view(x.shape)


def split_partitions(A: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A (…, 2, V, V) → partition 0's diagonal (…, V) and partition 1 (…, V, V).

    Partition 0 holds only self links (`model.graph`), so its column sums are its diagonal."""
    return A[..., 0, :, :].sum(-2), A[..., 1, :, :]


class HOGCN(nn.Module):
    def __init__(self, config: HOGCNConfig, descriptors: np.ndarray) -> None:
        """descriptors: (6, 360) U per category in the order of `Category`, as stored."""
        super().__init__()
        self.config = c = config
        v = c.variant
        assert descriptors.shape == (len(Category), D), descriptors.shape
        # U is in metres and radians, ~0.01–0.3: standardise it once, with constants that are
        # part of the model (they travel in the checkpoint).
        U = torch.as_tensor(descriptors, dtype=torch.float32)
        self.register_buffer("U", (U - U.mean()) / U.std())
        code = torch.kron(torch.eye(len(Category)), torch.ones(1, D // len(Category)))  # (6, D)
        self.register_buffer("code", (code - code.mean()) / code.std(), persistent=False)
        self.register_buffer("A_h", torch.as_tensor(human_graph()))
        self.register_buffer("A_ho", torch.as_tensor(human_object_graphs()))
        steps = torch.arange(1, T_OUT + 1, dtype=torch.float32)  # future frames 1…10
        self.register_buffer("steps", steps, persistent=False)

        # Positions and velocities, 3 + 3 channels per node.
        self.human_norm = nn.BatchNorm1d(6 * V_HUMAN) if c.input_norm else None
        self.human_branch = nn.ModuleList(
            [STGConv(6, c.human_channels), STGConv(c.human_channels, c.human_channels)]
        )
        self.uses_object = v is not Variant.BASEGCN
        context = {
            Variant.HOGCN: D,
            Variant.ONEHOT: D,
            Variant.NODESC: 0,
            Variant.BASEGCN: 0,
        }[v]
        if self.uses_object:
            # Keypoint position and velocity, offsets to both hands (12 channels), and the
            # descriptor broadcast to every keypoint and frame. A 1×1 convolution of the
            # concatenation is W_kp·kp + W_U·U; U is the same everywhere, so W_U·U is computed
            # once per window and broadcast (the same function, 360× less work).
            self.object_norm = nn.BatchNorm1d(12 * NUM_KEYPOINTS) if c.input_norm else None
            self.object_in = nn.Conv2d(12, 64, 1)
            self.context_in = nn.Linear(context, 64, bias=False) if context else None
            self.object_encoder = nn.Sequential(
                nn.BatchNorm2d(64),
                nn.ReLU(inplace=True),
                nn.Conv2d(64, c.object_channels, 1),
                nn.BatchNorm2d(c.object_channels),
                nn.ReLU(inplace=True),
            )
        widths = [c.human_channels] + [c.fusion_channels] * c.fusion_blocks
        self.fusion = nn.ModuleList([STGConv(a, b) for a, b in pairwise(widths)])
        nodes = V_ALL if self.uses_object else V_HUMAN

        # Object head: weighted pooling over the descriptor (or the frame-K keypoints), ST fusion.
        self.pooled_size = {
            Variant.HOGCN: D,
            Variant.ONEHOT: D,
            Variant.NODESC: 36,
            Variant.BASEGCN: 0,
        }[v]
        if self.pooled_size:
            # A 1×1 convolution to D channels averaged over frames and nodes is the average
            # mapped by one linear layer: the same weights, computed on the average.
            self.weighting = nn.Linear(c.fusion_channels, self.pooled_size)
        self.st_fusion = nn.Sequential(
            nn.Linear(c.fusion_channels * (T_IN + nodes), c.fused_features),
            nn.ReLU(inplace=True),
            nn.Dropout(c.dropout),
        )
        self.object_head = nn.Sequential(
            nn.Linear(c.fused_features + self.pooled_size, 256),
            nn.ReLU(inplace=True),
            nn.Linear(256, T_OUT * 7),
        )

        # Human head: graph convolutions, then one channel per future frame, then a shared FC.
        self.human_head = STGConv(c.fusion_channels, c.head_channels)
        self.to_frames = nn.Conv2d(c.head_channels, T_OUT, 1)
        self.to_pose = nn.Linear(T_IN * nodes, V_HUMAN * 3)

    def forward(
        self,
        human: torch.Tensor,
        keypoints: torch.Tensor,
        descriptor: torch.Tensor | None,
        category: torch.Tensor,
        *,
        node_major: bool | None = None,
    ) -> dict[str, torch.Tensor]:
        """human (N, 3, 10, 21), keypoints (N, 3, 10, 12), category (N,) → see module docstring.

        `descriptor` is accepted for the common interface; U comes from the model's own buffer by
        category, so that training and serving cannot disagree on it.

        `node_major`: the layout of the graph convolutions, the same function either way
        (tests/model/test_hogcn.py). By default PyTorch runs them node-major, (N, V, T, C),
        which is cheaper on a CPU (the backward pass most), and the ONNX export channels-first,
        (N, C, T, V), which ONNX Runtime runs faster (README, "The model")."""
        if node_major is None:
            node_major = not torch.onnx.is_in_onnx_export()
        node_axis = 1 if node_major else 3

        def block(conv: STGConv, x: torch.Tensor, graph) -> torch.Tensor:
            return conv.forward_nodes(x, *graph) if node_major else conv(x, *graph)

        x = _normalised(self.human_norm, torch.cat([human, velocity(human, 2)], 1))  # (N, 6, T, 21)
        if node_major:
            x = x.permute(0, 3, 2, 1)
        graph_h = split_partitions(self.A_h)
        for conv in self.human_branch:
            x = block(conv, x, graph_h)
        v = self.config.variant
        if self.uses_object:
            hands = human[:, :, :, [LEFT_HAND, RIGHT_HAND]]  # (N, 3, T, 2)
            offsets = [keypoints - hands[..., i : i + 1] for i in range(2)]  # each (N, 3, T, 12)
            o = _normalised(
                self.object_norm, torch.cat([keypoints, velocity(keypoints, 2), *offsets], 1)
            )
            o = self.object_in(o)  # (N, 64, T, 12)
            if self.context_in is not None:
                o = o + self.context_in(self._context(category))[:, :, None, None]
            o = self.object_encoder(o)  # (N, C, T, 12)
            if node_major:
                o = o.permute(0, 3, 2, 1)
            x = torch.cat([x, o], node_axis)  # (N, C, T, 33) or (N, 33, T, C)
            self_weight, neighbours = split_partitions(self.A_ho)  # (6, 33), (6, 33, 33)
            graph = self_weight[category], neighbours[category]  # per window
        else:
            graph = graph_h
        for conv in self.fusion:
            x = block(conv, x, graph)  # (N, C_f, T, V) or (N, V, T, C_f)
        h = block(self.human_head, x, graph)
        if node_major:  # back to (N, C, T, V), as views
            x = x.permute(0, 3, 2, 1)
            frames = self.to_frames
            h = nn.functional.linear(h, frames.weight.flatten(1), frames.bias).permute(0, 3, 2, 1)
        else:
            h = self.to_frames(h)  # (N, 10, T, V)

        # ST fusion: what happens over time (pooled over nodes) and where (pooled over time).
        fused = self.st_fusion(torch.cat([x.mean(3).flatten(1), x.mean(2).flatten(1)], 1))  # (N, F)
        features = [fused]
        if self.pooled_size:
            w = self.weighting(x.mean((2, 3)))  # (N, D): weights for the descriptor's entries
            if v is Variant.NODESC:  # the frame-K keypoints take the descriptor's place (§V)
                target = keypoints[:, :, -1].transpose(1, 2).reshape(-1, 36)
            else:
                target = self._context(category)
            features.append(w * target)
        out = self.object_head(torch.cat(features, 1)).view(-1, T_OUT, 7)
        delta = out[..., :6]
        if self.config.velocity_residual:
            centre = keypoints.mean(3)  # (N, 3, T)
            step = (centre[:, :, -1] - centre[:, :, -2])[:, None]  # (N, 1, 3), per window step
            delta = torch.cat([delta[..., :3] + self.steps[:, None] * step, delta[..., 3:]], -1)

        offsets = self.to_pose(h.flatten(2)).view(-1, T_OUT, V_HUMAN, 3)
        last = human[:, :, -1].transpose(1, 2)  # (N, 21, 3): poses are residuals on frame K
        return {
            "human": last[:, None] + offsets,
            "delta": delta,
            "moving_logit": out[..., 6],
        }

    def _context(self, category: torch.Tensor) -> torch.Tensor:
        """U or the block one-hot code of each window's category, standardised: (N, D)."""
        if self.config.variant is Variant.ONEHOT:
            return self.code[category]
        return self.U[category]


def _normalised(norm: nn.BatchNorm1d | None, x: torch.Tensor) -> torch.Tensor:
    """`HOGCNConfig.input_norm`: x (N, C, T, V) through a batch norm over its C·V channels (one
    per channel and node, over windows and frames); x itself where there is none."""
    if norm is None:
        return x
    n, c, t, v = x.shape
    y = norm(x.permute(0, 1, 3, 2).reshape(n, c * v, t))
    return y.view(n, c, v, t).permute(0, 1, 3, 2)
