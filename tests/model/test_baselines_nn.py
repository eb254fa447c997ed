"""The learned baselines C-TE and CAHMP: the shared interface, gradients, and that they can learn."""

import dataclasses

import pytest
import torch
from torch.nn.functional import binary_cross_entropy_with_logits, mse_loss

from model.cahmp import CAHMP, CAHMPConfig
from model.cte import CTE, CTEConfig

N = 8
MODELS = {
    "cte": lambda: CTE(CTEConfig()),
    "cte-positions": lambda: CTE(CTEConfig(input_norm=False, velocity_inputs=False)),
    "cahmp": lambda: CAHMP(CAHMPConfig()),
    "cahmp-frozen": lambda: CAHMP(CAHMPConfig(update_context=False)),
    "cahmp-positions": lambda: CAHMP(CAHMPConfig(velocity_inputs=False)),
    "cte-input-norm": lambda: CTE(CTEConfig(velocity_inputs=False)),
    "cahmp-input-norm": lambda: CAHMP(CAHMPConfig(input_norm=True, velocity_inputs=False)),
    "cahmp-frozen-input-norm": lambda: CAHMP(
        CAHMPConfig(update_context=False, input_norm=True, velocity_inputs=False)
    ),
    "cahmp-first-frame-head": lambda: CAHMP(CAHMPConfig(later_frame_head=False)),
    "cahmp-no-readout": lambda: CAHMP(CAHMPConfig(first_frame_head=False, later_frame_head=False)),
    "cahmp-detached": lambda: CAHMP(
        CAHMPConfig(detach_human_feedback=True, detach_object_feedback=True)
    ),
}


@pytest.fixture(autouse=True)
def one_thread():
    """Batches of 8 gain nothing from intra-op threads, and on a shared machine idle threads
    spinning against another process make a 1 s test take 40 s."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def batch(seed: int = 0) -> dict[str, torch.Tensor]:
    """A random batch in the models' input layout (N, C, T, V), with plausible scales, and
    targets that move like motion does: each window's joints and object drift at a random
    constant rate from frame K on, and the object starts moving at a random frame. (Targets
    drawn independently per future frame are no motion: an autoregressive residual decoder such
    as CAHMP's needs far more than 100 steps to memorise such noise.)
    """
    g = torch.Generator().manual_seed(seed)
    human = 0.3 * torch.randn(N, 3, 10, 21, generator=g)
    human[:, 2] += 1.0  # standing: joints around 1 m up
    keypoints = 0.3 * torch.randn(N, 3, 10, 12, generator=g)
    keypoints += torch.tensor([0.8, 0.0, 0.5])[None, :, None, None]  # in front of the person
    steps = torch.arange(1, 11, dtype=torch.float32)  # δ
    pose_K = human[:, :, -1].transpose(1, 2)  # (N, 21, 3)
    joint_rate = 0.05 * torch.randn(N, 1, 21, 3, generator=g)  # metres per 0.1 s
    onset = torch.randint(0, 11, (N, 1), generator=g)
    return {
        "human": human,
        "keypoints": keypoints,
        "descriptor": torch.randn(N, 360, generator=g),
        "category": torch.randint(0, 6, (N,), generator=g),
        "true_human": pose_K[:, None] + steps[None, :, None, None] * joint_rate,
        "true_delta": steps[None, :, None] * 0.05 * torch.randn(N, 1, 6, generator=g),
        "true_moving": (steps[None] > onset).float(),
    }


def loss_of(out: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> torch.Tensor:
    return (
        mse_loss(out["human"], b["true_human"])
        + mse_loss(out["delta"], b["true_delta"])
        + binary_cross_entropy_with_logits(out["moving_logit"], b["true_moving"])
    )


def run(model: torch.nn.Module, b: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return model(b["human"], b["keypoints"], b["descriptor"], b["category"])


@pytest.mark.parametrize("name", MODELS)
def test_output_shapes_dtypes_finite(name):
    torch.manual_seed(0)
    model = MODELS[name]().eval()
    b = batch()
    with torch.inference_mode():
        out = run(model, b)
    assert set(out) == {"human", "delta", "moving_logit"}
    assert out["human"].shape == (N, 10, 21, 3)
    assert out["delta"].shape == (N, 10, 6)
    assert out["moving_logit"].shape == (N, 10)
    for key, value in out.items():
        assert value.dtype == torch.float32, key
        assert torch.isfinite(value).all(), key


@pytest.mark.parametrize("name", MODELS)
def test_human_is_a_residual_on_the_frame_K_pose(name):
    """Freshly initialised, the output layers are small: predictions start near "stand still"."""
    torch.manual_seed(0)
    model = MODELS[name]().eval()
    b = batch()
    with torch.inference_mode():
        out = run(model, b)
    pose_K = b["human"][:, :, -1].transpose(1, 2)  # (N, 21, 3)
    offset = (out["human"] - pose_K[:, None]).norm(dim=-1)
    assert offset.mean() < 0.5 * b["human"].std()


@pytest.mark.parametrize("name", MODELS)
def test_descriptor_and_category_are_ignored(name):
    torch.manual_seed(0)
    model = MODELS[name]().eval()
    b = batch()
    with torch.inference_mode():
        out = run(model, b)
        other = model(b["human"], b["keypoints"], -b["descriptor"], (b["category"] + 1) % 6)
    for key in out:
        torch.testing.assert_close(out[key], other[key])


@pytest.mark.parametrize("name", MODELS)
def test_gradients_reach_every_parameter(name):
    torch.manual_seed(0)
    model = MODELS[name]().train()
    b = batch()
    loss_of(run(model, b), b).backward()
    for pname, p in model.named_parameters():
        assert p.grad is not None, pname
        assert torch.isfinite(p.grad).all(), pname
        assert p.grad.abs().sum() > 0, pname


# The frozen-context variant shares every layer with the default one; training it too would
# double the cost of the slowest test for no new code path.
@pytest.mark.parametrize("name", ["cte", "cahmp"])
def test_overfits_one_small_batch(name):
    torch.manual_seed(0)
    model = MODELS[name]().train()
    b = batch()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    with torch.no_grad():
        first = loss_of(run(model.eval(), b), b).item()
    model.train()
    for _ in range(100):
        opt.zero_grad()
        loss = loss_of(run(model, b), b)
        loss.backward()
        opt.step()
    with torch.no_grad():
        last = loss_of(run(model.eval(), b), b).item()
    assert last < 0.5 * first, (first, last)


def test_configs_are_frozen_and_validated():
    with pytest.raises(dataclasses.FrozenInstanceError):
        CTEConfig().hidden = 3  # type: ignore[misc]
    with pytest.raises(ValueError, match="kernel_size"):
        CTEConfig(kernel_size=4)
    with pytest.raises(ValueError, match="input_dropout"):
        CTEConfig(input_dropout=1.0)
    with pytest.raises(ValueError, match="motion_hidden"):
        CAHMPConfig(motion_hidden=0)
    with pytest.raises(ValueError, match="n_joints"):
        CAHMPConfig(n_joints=5)
    # What their bundled checkpoints were trained with.
    for config, name, default in (
        (CTEConfig, "input_norm", True),
        (CTEConfig, "velocity_inputs", True),
        (CAHMPConfig, "input_norm", False),
    ):
        assert getattr(config(), name) is default
        with pytest.raises(ValueError, match=rf"{config.__name__}.{name} must be true or false"):
            config(**{name: "yes"})


def _standardised(x: torch.Tensor, dims) -> None:
    """Each feature of x has mean 0 and standard deviation 1 over `dims`."""
    torch.testing.assert_close(x.mean(dims), torch.zeros_like(x.mean(dims)), atol=1e-5, rtol=0)
    std = x.std(dims, unbiased=False)
    torch.testing.assert_close(std, torch.ones_like(std), atol=1e-3, rtol=0)


def test_cte_input_norm_standardises_each_coordinate():
    """`input_norm`: the first convolution sees each of the 99 coordinates standardised over the
    batch's windows and frames, whatever the lab's units put them at."""
    torch.manual_seed(0)
    model = CTE(CTEConfig(velocity_inputs=False, input_dropout=0.0)).train()
    seen = []
    model.encoder_conv[1].register_forward_hook(lambda m, i, o: seen.append(i[0]))
    b = batch()
    run(model, b | {"human": 5 * b["human"] + 2})
    assert seen[0].shape == (N, 99, 10)
    _standardised(seen[0], (0, 2))


def test_cte_velocity_inputs_are_frame_differences():
    torch.manual_seed(0)
    model = CTE(CTEConfig(input_norm=False, input_dropout=0.0)).eval()
    seen = []
    model.encoder_conv[1].register_forward_hook(lambda m, i, o: seen.append(i[0]))
    b = batch()
    run(model, b)
    x = seen[0].view(N, 6, 33, 10)  # (N, position and velocity, node, frame)
    coordinates = torch.cat([b["human"], b["keypoints"]], 3).transpose(2, 3)
    torch.testing.assert_close(x[:, :3], coordinates)
    torch.testing.assert_close(x[:, 3:, :, 1:], coordinates.diff(dim=3))
    assert (x[:, 3:, :, 0] == 0).all()


def _motion_gru_inputs(config: CAHMPConfig, training: bool):
    """A CAHMP of `config` run on `batch()`: the model, the batch, its outputs, and what its
    motion GRU was given at each call (the observed frames, then each fed-back frame)."""
    torch.manual_seed(0)
    model = CAHMP(config).train(training)
    seen = []
    model.motion_rnn.register_forward_hook(lambda m, i, o: seen.append(i[0]))
    b = batch()
    return model, b, run(model, b), seen


@pytest.mark.parametrize("update_context", [True, False])
def test_cahmp_input_norm_scales_fed_back_frames_as_the_observed_ones(update_context):
    """The observed frames reach the node embeddings and the motion GRU standardised; each
    predicted frame fed back is scaled by the same statistics, so undoing that scaling gives
    back the pose the model just predicted (without the readout layers, whose frames are not
    the poses fed back: the next test)."""
    model, b, out, seen = _motion_gru_inputs(
        CAHMPConfig(input_norm=True, velocity_inputs=False, update_context=update_context,
                    first_frame_head=False, later_frame_head=False),
        training=True,
    )  # fmt: skip
    observed = seen[0]  # (N, 10, 63)
    _standardised(observed, (0, 1))
    raw = b["human"].permute(0, 2, 3, 1).flatten(2)
    mean, std = raw.mean((0, 1)), raw.std((0, 1), unbiased=False)
    assert len(seen) == 10
    for step, fed in enumerate(seen[1:]):  # (N, 1, 63): the pose predicted at step
        torch.testing.assert_close(
            fed[:, 0] * std + mean, out["human"][:, step].flatten(1), atol=1e-4, rtol=0
        )
    # Evaluation uses the running statistics the training passes kept, the batch's no more.
    model.eval()
    assert model.apply(lambda m: None) is model  # nn.Module.apply still reaches every layer
    torch.testing.assert_close(model.human_scale.running_mean, 0.1 * mean, atol=1e-5, rtol=0)


@pytest.mark.parametrize("first_frame_head", [True, False])
@pytest.mark.parametrize("later_frame_head", [True, False])
@pytest.mark.parametrize("update_context", [True, False])
def test_cahmp_velocity_inputs_are_in_metres_a_second_and_fed_back_from_the_frame_before(
    update_context, later_frame_head, first_frame_head
):
    """`velocity_inputs`: the motion GRU reads each observed frame's joints and their velocity
    over the 0.1 s since the frame before (zero for the first frame), and each fed-back frame
    its predicted pose and the velocity from the pose before it: frame K's for the first. A
    frame read out by a layer of its own (`first_frame_head`: K+1, `later_frame_head`: the
    others) is not the pose fed back, which is the shared layer's; any other is."""
    config = CAHMPConfig(update_context=update_context, first_frame_head=first_frame_head,
                         later_frame_head=later_frame_head)  # fmt: skip
    _, b, out, seen = _motion_gru_inputs(config, training=False)
    joints = b["human"].permute(0, 2, 3, 1).flatten(2)  # (N, 10, 63)
    observed = seen[0]  # (N, 10, 126)
    torch.testing.assert_close(observed[..., :63], joints)
    torch.testing.assert_close(observed[:, 1:, 63:], joints.diff(dim=1) / 0.1)
    assert (observed[:, 0, 63:] == 0).all()
    assert len(seen) == 10
    fed = torch.cat(seen[1:], 1)  # (N, 9, 126): the poses fed back after steps 1 … 9
    predicted = out["human"].flatten(2)[:, :9]
    for step in range(9):
        read_out = first_frame_head if step == 0 else later_frame_head
        apart = float((fed[:, step, :63] - predicted[:, step]).abs().max().detach())
        assert apart > 1e-3 if read_out else apart < 1e-6, (step, apart)
    poses = torch.cat([joints[:, -1:], fed[..., :63]], 1)  # frame K, then each pose fed back
    torch.testing.assert_close(fed[..., 63:], poses.diff(dim=1) / 0.1, atol=1e-4, rtol=0)


@pytest.mark.parametrize("detached", ["", "human", "object", "human object"])
def test_cahmp_detached_feedback_carries_no_gradient_to_later_frames(detached):
    """`detach_human_feedback`, `detach_object_feedback`: a predicted pose or keypoints fed back
    reach the next steps as values only. The object's later Δ depends on the human head only
    through the fed-back pose (the interactions recomputed on it), and the human's later poses
    on the object head only through the fed-back keypoints: each head gets a gradient from the
    other's later frames unless its own feedback is detached."""
    torch.manual_seed(0)
    model = CAHMP(
        CAHMPConfig(
            detach_human_feedback="human" in detached, detach_object_feedback="object" in detached
        )
    )
    out = run(model, batch())
    for head, other, own in (
        (model.human_head, "delta", "human"),
        (model.object_head, "human", "object"),
    ):
        g = torch.autograd.grad(out[other][:, 1:].sum(), head.weight, retain_graph=True,
                                allow_unused=True)[0]  # fmt: skip
        reaches = g is not None and bool(g.abs().max() > 0)
        assert reaches is (own not in detached), (head, detached)


@pytest.mark.parametrize("readout", ["first", "later"])
def test_cahmp_readout_layers_move_their_own_frames_alone(readout):
    """`first_frame_head` (frame K+1) and `later_frame_head` (K+2 … K+10): a reported frame is
    the pose the recurrence went on from at the step before plus its readout layer's residual,
    which nothing adds to and nothing feeds back: shifting the layer moves its frames by the
    shift and nothing else, and no other frame's error reaches it. The shared layer reaches
    every frame after K+1 (through the poses the recurrence goes on from), not K+1."""
    torch.manual_seed(0)
    model = CAHMP(CAHMPConfig())
    layer = model.first_head if readout == "first" else model.later_head
    own = [0] if readout == "first" else list(range(1, 10))
    others = [t for t in range(10) if t not in own]
    b = batch()
    out = run(model, b)
    with torch.no_grad():
        layer.bias.add_(0.01)
        moved = run(model, b)
    shift = moved["human"] - out["human"]
    torch.testing.assert_close(shift[:, own], torch.full_like(shift[:, own], 0.01), atol=1e-6,
                               rtol=0)  # fmt: skip
    assert (shift[:, others] == 0).all()
    torch.testing.assert_close(moved["delta"], out["delta"], atol=0, rtol=0)

    def grad(frames, weight):
        g = torch.autograd.grad(out["human"][:, frames].sum(), weight, retain_graph=True,
                                allow_unused=True)[0]  # fmt: skip
        return 0.0 if g is None else float(g.abs().max())

    assert grad(others, layer.weight) == 0.0
    assert grad([0], model.human_head.weight) == 0.0
    assert all(grad([t], model.human_head.weight) > 0 for t in range(1, 10))
    off = CAHMP(CAHMPConfig(first_frame_head=False, later_frame_head=False))
    assert off.first_head is None and off.later_head is None


def test_small_enough_for_cpu_training():
    for name, make in MODELS.items():
        n = sum(p.numel() for p in make().parameters())
        assert 50_000 < n < 600_000, (name, n)
