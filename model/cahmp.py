"""CAHMP, context-aware human motion prediction (Corona et al., CVPR 2020): the human and the
objects of a scene are the nodes of a semantic graph whose interactions, weighted by graph
attention, give each node a context; a recurrent network carries the context through time, and
a second one, the human motion RNN, predicts residual poses autoregressively.

Here the graph has two nodes: the human (its 21 joints flattened) and the object (its 12
keypoints with their offsets to both hands).

    per frame t:  human x_h(t) (63) ── MLP ─┐
                  object x_o(t) (108) ─ MLP ─┤ node embeddings e_h, e_o
                                            graph attention: each node attends to itself and
                                            the other, α = softmax_j LeakyReLU(a·[W e_i, W e_j])
                                                   │ contexts c_h, c_o
    encoder (10 observed frames):  context GRU over c_i (shared by the nodes) → s_h, s_o
                                   motion GRU over x_h                         → m
    decoder (10 future frames, autoregressive):
        pose_{K+δ}  = pose_{K+δ−1} + Linear([m, s_h])      (residual pose, as Martinez et al.)
        reported:     pose_{K+δ−1} + Linear'([m, s_h])     (readout layers: one for K+1,
                                                            one for the later frames)
        Δ_{K+δ}     = Δ_{K+δ−1} + Linear(s_o)[:6];  moving_logit = Linear(s_o)[6]
        then the predicted pose and the keypoints Δ_{K+δ} carries the frame-K keypoints to are
        fed back: new node features, new attention (or, frozen, the last observed context),
        one step of each GRU.

Future joints are residuals on the frame-K pose: pose_{K+δ} = pose_K + Σ_{i≤δ} r_i, so a network
that outputs zero predicts "stand still"; the output layers are initialised small so that
training starts near that baseline. The pose fed back and summed is the shared layer's; the
frame reported adds a readout layer's residual to the pose before it instead (below).

Departures from the paper:
- One human and one object, so the semantic graph is fixed at two nodes with self-loops; the
  original handles several humans and objects, with edges chosen from the scene.
- Corona et al. describe an object node by its position and class; here it is the 12 keypoints
  and their offsets to both hands (HO-GCN's object representation, CONVENTIONS.md), with no
  class, because C-TE and CAHMP are not given category information in the HO-GCN paper.
- Their object branch predicts object positions; here the object head predicts the 6-DoF
  pose change Δ (accumulated as residuals in rotation-vector space, an output parametrisation
  only) and a moving logit, so that one training loop and the Trans./Rot. metrics serve every
  method. The HO-GCN paper reports no Trans./Rot. errors for CAHMP (Tables II and III), which
  suggests that its CAHMP predicted keypoint positions, not Δ; its MPJPE-O is therefore the
  only object number to compare with.
- Both of their variants exist (`update_context`): interactions updated on the predicted frames
  (default) or frozen at the last observed frame.
- Sizes (GRU widths 96 and 192, one layer each), activations and the single attention head are
  this project's choices, small enough to train on two CPU cores.
- `descriptor` and `category` are accepted and ignored: CAHMP is not given the object's dynamic
  descriptors in the HO-GCN paper.
- `velocity_inputs` (on by default) gives each node the velocities of its joints or
  keypoints beside their positions, as the graph networks and C-TE take them; Corona et al.
  feed positions alone.
- `input_norm` standardises each input feature by the observed frames' statistics (the
  batch's in training, running ones after) and scales the fed-back predicted frames by the
  same, as the graph networks standardise their inputs; the HO-GCN paper does not say how it
  scaled CAHMP's.
- `detach_human_feedback` and `detach_object_feedback` (off in the bundled models) feed the
  predicted poses or keypoints back without their gradient. With the poses detached CAHMP
  predicts the human better and the object worse. `first_frame_head` (on by default)
  reads frame K+1 out by a layer of its own on frame K, so that it is trained by its own
  error alone: a residual of the shared layer, part of every later pose, is pulled by every
  later frame's error, and without it frame K+1 was worse than constant velocity's
  (docs/experiments.md, "CAHMP's first predicted frame"). `later_frame_head` (on by default)
  reads frames K+2 … K+10 out the same way, by one more layer. Corona et al. report the pose
  the recurrence feeds back.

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

from capture.skeleton import LEFT_HAND, RIGHT_HAND
from capture.windows import SAMPLE_S
from model.geometry import apply_delta
from model.inputs import Standardise, flag, velocity

NODES = 2  # the human, the object


@dataclass(frozen=True)
class CAHMPConfig:
    n_joints: int = 21
    n_keypoints: int = 12
    n_future: int = 10
    node_dim: int = 64  # node embedding and attention message width
    # GRU widths: the cost of a forward pass is mostly these two GRUs run over 19 steps.
    context_hidden: int = 96  # context GRU, one state per node
    motion_hidden: int = 192  # human motion GRU
    # Corona et al.'s two variants: recompute the interactions on each predicted frame (True)
    # or keep the context of the last observed frame (False).
    update_context: bool = True
    # Initial scale of the output layers: predictions start near "stand still".
    output_init_scale: float = 0.1
    # Each input feature (the 63 joint coordinates, the 108 keypoint and offset values)
    # standardised by the observed frames' statistics, the fed-back predicted frames by the same
    # ones, as the graph networks' `input_norm` standardises theirs (README, "Results").
    input_norm: bool = False
    # Each node's features with the velocities of its joints or keypoints, in m/s (a frame's
    # difference over its 0.1 s), the motion GRU's input too; a fed-back frame's from the
    # frame before it. On the scale of the positions (about a metre) with no statistics, so
    # that a fed-back step is scaled by a constant, not by the observed steps' spread
    # (README, "Results"). Checkpoints saved before it was the default load with it off.
    velocity_inputs: bool = True
    # The predicted poses (`detach_human_feedback`) or keypoints (`detach_object_feedback`) fed
    # back to the encoder's inputs without their gradient, so that training cannot shape an
    # output for what it tells the next steps, only for its own error.
    detach_human_feedback: bool = False
    detach_object_feedback: bool = False
    # Frame K+1 read out by a layer of its own, which only that frame's error trains; the pose
    # the recurrence goes on from (and every later frame adds to) is still the shared layer's.
    # Checkpoints saved before it was the default load with it off.
    first_frame_head: bool = True
    # Frames K+2 … K+10 read out the same way, by one more layer: frame K+δ is the pose the
    # recurrence went on from at the step before plus that layer's residual on step δ's state,
    # which nothing later adds to, so each use of it is trained by its own frame's error alone.
    # Checkpoints saved before it was the default load with it off.
    later_frame_head: bool = True

    def __post_init__(self) -> None:
        for name in (
            "input_norm",
            "velocity_inputs",
            "detach_human_feedback",
            "detach_object_feedback",
            "first_frame_head",
            "later_frame_head",
        ):
            object.__setattr__(self, name, flag(f"CAHMPConfig.{name}", getattr(self, name)))
        for name in (
            "n_joints",
            "n_keypoints",
            "n_future",
            "node_dim",
            "context_hidden",
            "motion_hidden",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"CAHMPConfig.{name} must be positive, got {getattr(self, name)}")
        if max(LEFT_HAND, RIGHT_HAND) >= self.n_joints:
            raise ValueError(
                f"CAHMPConfig.n_joints = {self.n_joints} leaves out the hands "
                f"(joints {LEFT_HAND} and {RIGHT_HAND})"
            )
        if self.output_init_scale <= 0.0:
            raise ValueError(
                f"CAHMPConfig.output_init_scale must be positive, got {self.output_init_scale}"
            )


class GraphAttention(nn.Module):
    """One graph-attention step over fully connected nodes with self-loops (Veličković et al.).

    Shape: e (..., V, D) → context (..., V, D), weights (..., V, V) (rows: receiving node).
    """

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.W = nn.Linear(dim, dim, bias=False)
        self.a_dst = nn.Parameter(torch.randn(dim) / dim**0.5)
        self.a_src = nn.Parameter(torch.randn(dim) / dim**0.5)

    def forward(self, e: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.W(e)  # (..., V, D)
        score = (h @ self.a_dst)[..., :, None] + (h @ self.a_src)[..., None, :]  # (..., V, V)
        alpha = nn.functional.leaky_relu(score, 0.2).softmax(-1)
        return nn.functional.elu(alpha @ h), alpha


class CAHMP(nn.Module):
    def __init__(self, config: CAHMPConfig) -> None:
        super().__init__()
        self.config = c = config
        d = c.node_dim
        human_out = 3 * c.n_joints
        # The joints (and their velocities); the keypoints, their offsets to the left and the
        # right hand (and the keypoints' velocities).
        human_in = human_out * (2 if c.velocity_inputs else 1)
        object_in = 3 * c.n_keypoints * (4 if c.velocity_inputs else 3)
        self.embed_human = nn.Sequential(nn.Linear(human_in, d), nn.ELU(), nn.Linear(d, d))
        self.embed_object = nn.Sequential(nn.Linear(object_in, d), nn.ELU(), nn.Linear(d, d))
        self.attention = GraphAttention(d)
        self.context_rnn = nn.GRU(d, c.context_hidden, batch_first=True)
        self.motion_rnn = nn.GRU(human_in, c.motion_hidden, batch_first=True)
        state = c.motion_hidden + c.context_hidden  # what the human layers read: [m, s_h]
        self.human_head = nn.Linear(state, human_out)
        self.first_head = nn.Linear(state, human_out) if c.first_frame_head else None
        self.later_head = nn.Linear(state, human_out) if c.later_frame_head else None
        self.object_head = nn.Linear(c.context_hidden, 6 + 1)  # Δ increment, moving logit
        self.human_scale = Standardise(human_in) if c.input_norm else None
        self.object_scale = Standardise(object_in) if c.input_norm else None
        with torch.no_grad():
            for head in (self.human_head, self.first_head, self.later_head, self.object_head):
                if head is None:
                    continue
                head.weight.mul_(c.output_init_scale)
                head.bias.zero_()

    def features(
        self, pose: torch.Tensor, keypoints: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The human node's features (its joints) and the object node's (its keypoints and
        their offsets to both hands), each frame; with `velocity_inputs` the joints' and the
        keypoints' velocities too, in m/s (the first frame's zero).

        Shape: pose (N, T, V_h, 3), keypoints (N, T, V_o, 3) → (N, T, F_h), (N, T, F_o).
        """
        hands = torch.stack([pose[:, :, LEFT_HAND], pose[:, :, RIGHT_HAND]], 2)  # (N, T, 2, 3)
        offsets = keypoints[:, :, None] - hands[:, :, :, None]  # (N, T, 2, V_o, 3)
        joints, points = pose.flatten(2), keypoints.flatten(2)
        x_human, x_object = joints, torch.cat([points, offsets.flatten(2)], -1)
        if self.config.velocity_inputs:
            x_human = torch.cat([joints, velocity(joints, 1) / SAMPLE_S], -1)
            x_object = torch.cat([x_object, velocity(points, 1) / SAMPLE_S], -1)
        return x_human, x_object

    def contexts(self, x_human: torch.Tensor, x_object: torch.Tensor) -> torch.Tensor:
        """Node contexts of the human–object graph at each frame, from the nodes' features
        (`features`, scaled as the model's input).

        Shape: x_human (N, T, 3·V_h), x_object (N, T, 9·V_o) → (N, T, 2, D): human, object.
        """
        e = torch.stack([self.embed_human(x_human), self.embed_object(x_object)], 2)
        context, _ = self.attention(e)
        return context

    def forward(
        self,
        human: torch.Tensor,
        keypoints: torch.Tensor,
        descriptor: torch.Tensor | None = None,
        category: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        c = self.config
        N, _, T, V = human.shape
        assert human.shape[1] == 3 and human.shape[3] == c.n_joints, human.shape
        assert keypoints.shape == (N, 3, T, c.n_keypoints), keypoints.shape
        del descriptor, category  # not given to CAHMP in the HO-GCN paper
        d = c.node_dim

        pose_seq = human.permute(0, 2, 3, 1)  # (N, T, V_h, 3)
        kp_seq = keypoints.permute(0, 2, 3, 1)  # (N, T, V_o, 3)

        # Encoder: the interactions of every observed frame at once, then both GRUs.
        x_human, x_object = self.features(pose_seq, kp_seq)
        scaled = self._scaling(x_human, x_object)
        x_human, x_object = scaled(x_human, x_object)
        ctx = self.contexts(x_human, x_object)  # (N, T, 2, D)
        _, s = self.context_rnn(ctx.transpose(1, 2).reshape(N * NODES, T, d))  # (1, 2N, H_c)
        _, m = self.motion_rnn(x_human)  # (1, N, H_m)

        pose = pose_seq[:, -1].flatten(1)  # (N, 3·V_h), frame K
        kp_K = kp_seq[:, -1]  # (N, V_o, 3)
        kp = kp_seq[:, -1:]  # (N, 1, V_o, 3)
        delta = human.new_zeros(N, 6)
        last_ctx = ctx[:, -1:]  # (N, 1, 2, D)
        poses, deltas, logits = [], [], []
        for step in range(c.n_future):
            s_nodes = s[0].view(N, NODES, -1)  # (N, 2, H_c)
            previous_pose, previous_kp = pose, kp
            state = torch.cat([m[0], s_nodes[:, 0]], -1)
            pose = pose + self.human_head(state)
            obj = self.object_head(s_nodes[:, 1])  # (N, 7)
            delta = delta + obj[:, :6]
            readout = self.first_head if step == 0 else self.later_head
            # The frame reported: the shared layer's pose, or a readout's on the pose before.
            poses.append(pose if readout is None else previous_pose + readout(state))
            deltas.append(delta)
            logits.append(obj[:, 6])
            if step == c.n_future - 1:
                break
            # Feed the prediction back for the next frame, scaled as the observed ones were
            # (its velocities: from the frame before it).
            kp = apply_delta(kp_K, delta[:, None])  # (N, 1, V_o, 3)
            two_poses = torch.stack([previous_pose, pose], 1).view(N, 2, V, 3)
            two_kp = torch.cat([previous_kp, kp], 1)
            if c.detach_human_feedback:
                two_poses = two_poses.detach()
            if c.detach_object_feedback:
                two_kp = two_kp.detach()
            x_human, x_object = self.features(two_poses, two_kp)
            x_human, x_object = scaled(x_human[:, -1:], x_object[:, -1:])
            if c.update_context:
                last_ctx = self.contexts(x_human, x_object)  # (N, 1, 2, D)
            _, s = self.context_rnn(last_ctx.transpose(1, 2).reshape(N * NODES, 1, d), s)
            _, m = self.motion_rnn(x_human, m)

        return {
            "human": torch.stack(poses, 1).view(N, c.n_future, V, 3),  # (N, T_fut, V_h, 3)
            "delta": torch.stack(deltas, 1),  # (N, T_fut, 6)
            "moving_logit": torch.stack(logits, 1),  # (N, T_fut)
        }

    def _scaling(self, x_human: torch.Tensor, x_object: torch.Tensor):
        """`input_norm`: a function scaling frames' features by the statistics of the observed
        frames' (`Standardise`); the identity without it."""
        if self.human_scale is None:
            return lambda h, o: (h, o)
        stats_h = self.human_scale.statistics(x_human)
        stats_o = self.object_scale.statistics(x_object)
        return lambda h, o: (Standardise.scale(h, stats_h), Standardise.scale(o, stats_o))
