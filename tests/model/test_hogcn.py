"""HO-GCN: shapes, what each variant sees, invariance to the lab's frame, safe checkpoints, and
training that learns."""

import copy
import pickle

import numpy as np
import pytest
import torch
from torch import nn

from capture.geometry import axis_angle_to_matrix
from capture.objects import Category
from descriptors import cache
from model.hogcn import HOGCN, HOGCNConfig, Variant
from model.methods import Method, build, descriptor_matrix
from model.predictor import Predictor
from model.train import ADDED_FIELDS, TrainConfig, load_checkpoint, save_checkpoint, train


@pytest.fixture(scope="module")
def U():
    return descriptor_matrix(cache.load())


def _inputs(n=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(n, 3, 10, 21, generator=g) * 0.3, torch.randn(n, 3, 10, 12, generator=g) * 0.3,
            torch.tensor([0, 1, 4, 5][:n]))  # fmt: skip


@pytest.mark.parametrize("variant", list(Variant))
def test_shapes_and_gradients(U, variant):
    model = HOGCN(HOGCNConfig(variant=variant), U)
    h, k, c = _inputs()
    out = model(h, k, None, c)
    assert out["human"].shape == (4, 10, 21, 3) and out["delta"].shape == (4, 10, 6)
    assert out["moving_logit"].shape == (4, 10)
    (out["human"].sum() + out["delta"].sum() + out["moving_logit"].sum()).backward()
    dead = [
        n for n, p in model.named_parameters() if p.grad is None or not torch.isfinite(p.grad).all()
    ]
    assert not dead, dead


def test_graph_convolution_is_the_einsum_over_both_partitions():
    """STGConv scales by partition 0 (self links only) and multiplies by partition 1: the same
    function as Σ_k y_k A_k, for the shared graph H and per-window graphs H+O."""
    from model.graph import human_graph, human_object_graphs
    from model.hogcn import STGConv, split_partitions

    A_h, A_ho = torch.as_tensor(human_graph()), torch.as_tensor(human_object_graphs())
    for A in (A_h, *A_ho):
        assert torch.equal(A[0], torch.diag(torch.diagonal(A[0])))  # partition 0: self links
    block = STGConv(6, 8).eval()
    g = torch.Generator().manual_seed(1)
    for x, A in [(torch.randn(3, 6, 10, 21, generator=g), A_h),
                 (torch.randn(3, 6, 10, 33, generator=g), A_ho[torch.tensor([0, 3, 5])])]:  # fmt: skip
        y = block.spatial(x).view(3, 2, 8, 10, x.shape[-1])
        expected = block.relu(
            block.temporal(torch.einsum("nkctv,nkvw->nctw", y, A.expand(3, *A.shape[-3:])))
            + block.residual(x)
        )
        with torch.no_grad():
            got = block(x, *split_partitions(A))
        assert torch.allclose(got, expected, atol=1e-5), (got - expected).abs().max()


@pytest.mark.parametrize("input_norm", [False, True])
@pytest.mark.parametrize("variant", list(Variant))
def test_both_layouts_compute_the_same_function(U, variant, input_norm):
    """Node-major (training's default) and channels-first (evaluation's and export's) layouts:
    the same outputs, the same gradients and the same batch-norm statistics, in training mode
    (batch statistics) and in evaluation mode (running ones). In float64, so that only a
    different function could differ by more than rounding."""
    torch.manual_seed(3)
    config = HOGCNConfig(variant=variant, dropout=0.0, input_norm=input_norm)
    first = HOGCN(config, U).double().train()
    second = copy.deepcopy(first)
    h, k = (x.double() for x in _inputs(6, seed=2)[:2])
    c = torch.tensor([0, 1, 2, 3, 4, 5])
    outs = []
    for model, node_major in ((first, True), (second, False)):
        out = model(h, k, None, c, node_major=node_major)
        sum((v**2).sum() for v in out.values()).backward()
        outs.append(out)
    for key in outs[0]:
        assert torch.allclose(outs[0][key], outs[1][key], atol=1e-10), key
    for (name, a), b in zip(first.named_parameters(), second.parameters(), strict=True):
        assert a.grad is not None and torch.allclose(a.grad, b.grad, atol=1e-9), name
    for (name, a), b in zip(first.named_buffers(), second.buffers(), strict=True):
        assert torch.allclose(a.double(), b.double(), atol=1e-10), name
    norms = (nn.BatchNorm1d, nn.BatchNorm2d)
    moved = [m.num_batches_tracked.item() for m in first.modules() if isinstance(m, norms)]
    assert moved and set(moved) == {1}  # every norm saw the batch once, in both layouts
    first.eval()
    with torch.no_grad():
        a, b = first(h, k, None, c, node_major=True), first(h, k, None, c, node_major=False)
    for key in a:
        assert torch.allclose(a[key], b[key], atol=1e-10), key


def test_what_each_variant_sees(U):
    h, k, _ = _inputs(2)
    chair, box = torch.tensor([0, 0]), torch.tensor([3, 3])
    # w/o Desc still tells a chair from a box: graph H+O links the keypoints by the category's
    # conceptual model. BaseGCN, on graph H alone, cannot.
    for variant, sees_category in [(Variant.HOGCN, True), (Variant.ONEHOT, True), (Variant.NODESC, True),
                                   (Variant.BASEGCN, False)]:  # fmt: skip
        model = HOGCN(HOGCNConfig(variant=variant), U).eval()
        with torch.no_grad():
            a, b = model(h, k, None, chair)["delta"], model(h, k, None, box)["delta"]
        assert (not torch.allclose(a, b)) == sees_category, variant
    # BaseGCN ignores the object altogether.
    model = HOGCN(HOGCNConfig(variant=Variant.BASEGCN), U).eval()
    with torch.no_grad():
        a = model(h, k, None, chair)["human"]
        b = model(h, k * 2, None, chair)["human"]
    assert torch.allclose(a, b)


def test_velocity_residual_starts_from_constant_velocity(U):
    """`velocity_residual`: the head's translation is added to the centroid's last observed step,
    repeated, so a head that says nothing predicts constant velocity (and the rotation and the
    moving logit are the head's alone); off by default; a value other than true or false is
    named."""
    h, k, c = _inputs()
    ramp = torch.linspace(0, 0.45, 10)[:, None] * torch.tensor([1.0, 0.5, 0])  # (10, 3), m
    k = k[:, :, :1] + ramp.T[None, :, :, None]  # a rigid shape sliding 5 cm a step
    plain = HOGCN(HOGCNConfig(), U).eval()
    model = HOGCN(HOGCNConfig(velocity_residual=True), U).eval()
    for m in (plain, model):
        last = m.object_head[-1]
        torch.nn.init.zeros_(last.weight), torch.nn.init.zeros_(last.bias)
    with torch.no_grad():
        delta, zero = model(h, k, None, c)["delta"], plain(h, k, None, c)["delta"]
    step = torch.tensor([0.05, 0.025, 0.0])
    want = torch.arange(1, 11)[:, None] * step  # (10, 3): the last step, 1…10 times
    torch.testing.assert_close(delta[..., :3], want.expand(4, 10, 3), atol=1e-6, rtol=0)
    assert torch.equal(delta[..., 3:], zero[..., 3:]) and not zero.any()
    assert HOGCNConfig().velocity_residual is False
    assert HOGCNConfig(velocity_residual=1).velocity_residual is True
    with pytest.raises(ValueError, match=r"velocity_residual must be true or false.*got 'yes'"):
        HOGCNConfig(velocity_residual="yes")


def test_input_norm_standardises_each_channel_of_each_node(U):
    """`input_norm`: the first layers of the human and the object branches see each input
    channel of each node (position, velocity, offsets to the hands) at mean 0 and variance 1
    over the batch's windows and frames, so that a velocity of a few centimetres a frame weighs
    as much as a position; the model still exports to ONNX Runtime and matches eager PyTorch
    there; on by default; a value other than true or false is named."""
    from model.runtime import OnnxRunner

    h, k, _ = _inputs(8)
    c = torch.tensor([0, 1, 2, 3, 4, 5, 0, 3])
    h = h + torch.linspace(0, 0.3, 10)[:, None] * 0.1  # velocities of 3 mm a frame
    seen = {}
    model = HOGCN(HOGCNConfig(input_norm=True), U).train()
    hooks = [layer.register_forward_pre_hook(lambda m, i, name=name: seen.setdefault(name, i[0]))
             for name, layer in (("human", model.human_branch[0].spatial), ("object", model.object_in))]  # fmt: skip
    model(h, k, None, c, node_major=False)  # where the first layers run as modules
    for hook in hooks:
        hook.remove()
    assert set(seen) == {"human", "object"}
    for name, x in seen.items():  # (N, C, T, V)
        assert x.shape[1] == {"human": 6, "object": 12}[name]
        mean, var = x.mean((0, 2)), x.var((0, 2), unbiased=False)
        torch.testing.assert_close(mean, torch.zeros_like(mean), atol=1e-5, rtol=0)
        torch.testing.assert_close(var, torch.ones_like(var), atol=1e-3, rtol=0)
    OnnxRunner(model.eval()).close()  # checks the export against eager PyTorch, or raises
    assert HOGCNConfig().input_norm is True
    with pytest.raises(ValueError, match=r"input_norm must be true or false.*got 'yes'"):
        HOGCNConfig(input_norm="yes")


@pytest.mark.parametrize("method", [Method.HOGCN, Method.BASEGCN, Method.CTE, Method.CAHMP])
def test_checkpoints_from_before_an_input_option_load_without_it(tmp_path, U, method):
    """A checkpoint whose configuration predates an input option that is now the default
    (`input_norm`; C-TE's and CAHMP's `velocity_inputs`: no such key) was trained without it:
    `load_checkpoint` (which prediction and fine-tuning both read it through) gives it with the
    option off, and the Predictor runs it as saved; a fresh model has it on."""
    added = ADDED_FIELDS[method.value]
    model, cfg = build(method, cache.load(), added)
    for field in added:
        del cfg[field]
    path = tmp_path / f"{method.value}.pt"
    save_checkpoint(path, model=model, method=method, model_config=cfg,
                    meta={"descriptor_hash": cache.load().hash})  # fmt: skip
    assert all(load_checkpoint(path)["model_config"][f] is False for f in added)
    p = Predictor.load(method, path, backend="torch")
    assert all(getattr(p.model.config, f) is False for f in added)
    h, k, _ = _inputs(2)
    with torch.inference_mode():
        torch.testing.assert_close(
            p.model(h, k, None, torch.tensor([0, 4])),
            model.eval()(h, k, None, torch.tensor([0, 4])),
        )
    fresh = build(method, cache.load())[0].config
    assert all(getattr(fresh, f) is True for f in added)


def test_predictions_move_with_the_lab_frame(tmp_path, U):
    """Rotate a window about the vertical and shift it: predictions follow within 1 mm."""
    model, cfg = build(Method.HOGCN, cache.load())
    path = tmp_path / "hogcn.pt"
    save_checkpoint(path, model=model, method=Method.HOGCN, model_config=cfg,
                    meta={"descriptor_hash": cache.load().hash})  # fmt: skip
    p = Predictor.load("hogcn", path)
    rng = np.random.default_rng(0)
    human = rng.normal(size=(3, 10, 21, 3)) * 0.2 + [0.0, 0.0, 1.0]
    kp = rng.normal(size=(3, 10, 12, 3)) * 0.2 + [0.6, 0.0, 0.4]
    R = axis_angle_to_matrix(np.array([0.0, 0.0, 1.3]))
    shift = np.array([2.5, -1.0, 0.0])
    a = p.predict(human, kp, ["chair1", "box7", "table"])
    b = p.predict(human @ R.T + shift, kp @ R.T + shift, ["chair1", "box7", "table"])
    np.testing.assert_allclose(b.human, a.human @ R.T + shift, atol=1e-3)
    np.testing.assert_allclose(b.object_keypoints, a.object_keypoints @ R.T + shift, atol=1e-3)
    np.testing.assert_allclose(b.delta[..., :3], a.delta[..., :3] @ R.T, atol=1e-3)


def test_bad_inputs_are_named(tmp_path):
    p = Predictor.load("zero-velocity")
    ok_h, ok_k = np.zeros((1, 10, 21, 3)), np.zeros((1, 10, 12, 3))
    with pytest.raises(ValueError, match=r"human must have shape"):
        p.predict(np.zeros((1, 9, 21, 3)), ok_k, ["chair1"])
    with pytest.raises(ValueError, match="'sofa'"):
        p.predict(ok_h, ok_k, ["sofa"])
    bad = ok_k.copy()
    bad[0, 3, 2, 1] = np.nan
    with pytest.raises(ValueError, match=r"object_keypoints holds nan at index \(0, 3, 2, 1\)"):
        p.predict(ok_h, bad, ["chair1"])
    with pytest.raises(ValueError, match="'pointnet'"):
        Predictor.load("pointnet")


class _Evil:
    def __reduce__(self):
        return (print, ("ran code",))


def test_checkpoints_load_weights_only(tmp_path):
    evil = tmp_path / "evil.pt"
    with open(evil, "wb") as f:
        pickle.dump({"version": 1, "state_dict": {}, "x": _Evil()}, f, protocol=2)
    with pytest.raises(ValueError, match="cannot be loaded safely"):
        load_checkpoint(evil)
    with pytest.raises(ValueError, match="does not exist"):
        Predictor.load("hogcn", tmp_path / "missing.pt")


@pytest.mark.parametrize("precision", ["fp32", "bf16"])
def test_training_learns_and_beats_zero_velocity(tmp_path, precision):
    """A few epochs on a tiny synthetic dataset, in either training precision: the loss falls
    and the model beats zero-velocity."""
    from capture.synth.synthesize import synthesize_dataset
    from capture.windows import Split, SplitMode, load_windows, split_windows
    from model.evaluate import window_errors

    data = synthesize_dataset(tmp_path / "data", n_takes=8, seed=5, workers=2).parent
    out = tmp_path / "hogcn.pt"
    result = train(
        Method.HOGCN,
        data,
        out,
        TrainConfig(max_epochs=10, patience=10, seed=0, split="window", precision=precision),
        progress=False,
    )
    assert load_checkpoint(out)["train_config"]["precision"] == precision
    history = load_checkpoint(out.with_name("hogcn.run") / "last.pt")["history"]
    assert history[-1]["train_loss"] < 0.7 * history[0]["train_loss"], history
    assert result["best_epoch"] >= 1
    w = load_windows(data)
    train_windows = w.subset(np.flatnonzero(split_windows(w, SplitMode.WINDOW) == Split.TRAIN))
    model = window_errors(Predictor.load("hogcn", out), train_windows)
    zero = window_errors(Predictor.load("zero-velocity"), train_windows)
    assert model["mpjpe_h_mm"].mean() < zero["mpjpe_h_mm"].mean()
    assert (out.with_name("hogcn.run") / "loss.png").is_file()


def test_categories_order_is_fixed():
    # Checkpoints store U by category index: the order must not change silently.
    assert [c.value for c in Category] == ["chair", "board", "tripod", "box", "table", "basket"]


def test_window_dataset_serves_canonical_windows(paper_sample_path, tmp_path):
    from capture.importers.paper import import_paper
    from capture.take import save, write_manifest
    from model.data import WindowDataset

    for i, t in enumerate(import_paper(paper_sample_path)):
        save(t, tmp_path / f"real{i}.npz")
    write_manifest(tmp_path)
    ds = WindowDataset.from_dir(tmp_path)
    assert len(ds) == 18
    item = ds[3]
    assert item["human_in"].shape == (3, 10, 21) and item["keypoints_out"].shape == (10, 12, 3)
    # Canonical: the hips at frame K stand over the origin.
    assert torch.allclose(item["human_in"][:2, -1, 0], torch.zeros(2), atol=1e-5)
    assert list((tmp_path).glob("windows-*.npz")), "windows are cached beside the takes"


def test_fine_tuning_starts_from_the_checkpoint(tmp_path):
    """`--init`: the fine-tuning run takes the checkpoint's architecture and weights (its first
    validation loss is the pretrained model's, far below a fresh model's), records where it
    started, and refuses a checkpoint of another method."""
    from capture.synth.synthesize import synthesize_dataset

    base = synthesize_dataset(tmp_path / "base", n_takes=6, seed=5, workers=2).parent
    lab = synthesize_dataset(tmp_path / "lab", n_takes=4, seed=9, workers=2).parent
    small = {
        "human_channels": 16,
        "object_channels": 16,
        "fusion_channels": 16,
        "head_channels": 16,
    }
    quick = TrainConfig(max_epochs=4, patience=4, split="window")
    pre = tmp_path / "pre.pt"
    train(Method.HOGCN, base, pre, quick, model_config=small, progress=False)
    one = TrainConfig(max_epochs=1, patience=1, split="window", lr=1e-4)
    fresh = tmp_path / "fresh.pt"
    train(Method.HOGCN, lab, fresh, one, model_config=small, progress=False)
    tuned = tmp_path / "tuned.pt"
    train(Method.HOGCN, lab, tuned, one, init=pre, progress=False)  # no model_config: the init's
    doc = load_checkpoint(tuned)
    assert doc["model_config"]["fusion_channels"] == 16
    assert doc["init"]["checkpoint"] == str(pre)
    assert doc["init"]["data_hash"] == load_checkpoint(pre)["data_hash"] != doc["data_hash"]
    assert doc["val_metrics"]["loss"] < 0.95 * load_checkpoint(fresh)["val_metrics"]["loss"]

    def distance(a, b):  # over the learned weights (U and the graphs are fixed buffers)
        sa, sb = load_checkpoint(a)["state_dict"], load_checkpoint(b)["state_dict"]
        keys = [k for k in sa if sa[k].is_floating_point() and k.endswith("weight")]
        return sum(float((sa[k] - sb[k]).norm() ** 2) for k in keys) ** 0.5

    assert distance(tuned, pre) < 0.2 * distance(fresh, pre)
    with pytest.raises(
        ValueError, match=r"is a 'hogcn' model; it cannot start a 'hogcn-nodesc' run"
    ):
        train(Method.HOGCN_NODESC, lab, tmp_path / "x.pt", one, init=pre, progress=False)


def test_train_sets_model_fields_from_the_command_line(tmp_path, capsys):
    """`hogcn train --set FIELD=VALUE`: the widths land in the checkpoint; an unknown field, a
    malformed pair, a resumed run of another architecture and widths with --init are refused
    with the field or the file named (exit status 2)."""
    from capture.synth.synthesize import synthesize_dataset
    from hogcn.cli import main

    data = synthesize_dataset(tmp_path / "data", n_takes=4, seed=5, workers=2).parent
    out = tmp_path / "narrow.pt"
    base = ["train", "--model", "hogcn", "--data", str(data), "--split", "window",
            "--max-epochs", "1", "--json"]  # fmt: skip
    widths = [f"--set={k}=16" for k in ("human_channels", "object_channels", "fusion_channels")]
    flags = ["--set", "head_channels=8", "--set", "velocity_residual=true"]
    assert main([*base, "--out", str(out), *widths, *flags]) == 0
    config = load_checkpoint(out)["model_config"]
    assert (config["fusion_channels"], config["head_channels"]) == (16, 8)
    assert config["velocity_residual"] is True
    capsys.readouterr()

    def refused(*extra) -> str:
        assert main([*base, *extra]) == 2
        return capsys.readouterr().err

    err = refused("--out", str(tmp_path / "a.pt"), "--set", "bogus=1")
    assert "no model configuration field 'bogus'" in err and "fusion_channels" in err
    assert "--set expects FIELD=VALUE, got 'fusion_channels'" in refused(
        "--out", str(tmp_path / "b.pt"), "--set", "fusion_channels"
    )
    assert "narrow.run/last.pt is a run of another architecture" in refused("--out", str(out))
    assert "takes the architecture of its init checkpoint" in refused(
        "--out", str(tmp_path / "c.pt"), "--init", str(out), *widths
    )


def test_lr_drop_goes_back_to_the_best_epoch_once_then_stops(tmp_path, monkeypatch):
    """`lr_drop`: at the first early stop the run goes on from the best weights at a lower
    learning rate, and stops at the next; without it, it stops at the first. Validation losses
    are scripted so that the epochs are known."""
    import model.train as train_module
    from capture.synth.synthesize import synthesize_dataset

    data = synthesize_dataset(tmp_path / "data", n_takes=4, seed=5, workers=2).parent
    small = {"human_channels": 8, "object_channels": 8, "fusion_channels": 8, "head_channels": 8}
    losses = [1.0, 0.9, 0.95, 0.97, 0.8, 0.85, 0.86, 0.7]

    def scripted(*_):
        loss = losses[scripted.calls]
        scripted.calls += 1
        return {"loss": loss, "mpjpe_o": loss, "mpjpe_h": loss}

    monkeypatch.setattr(train_module, "evaluate_loss", scripted)
    runs = {}
    for drop in (0.0, 0.3):
        scripted.calls = 0
        out = tmp_path / f"drop{drop}" / "hogcn.pt"
        config = TrainConfig(max_epochs=8, patience=2, split="window", lr=1e-3, lr_drop=drop)
        runs[drop] = train(Method.HOGCN, data, out, config, model_config=small, progress=False)
        runs[drop]["lr"] = load_checkpoint(out.with_name("hogcn.run") / "last.pt")["optimizer"][
            "param_groups"
        ][0]["lr"]
    plain, dropped = runs[0.0], runs[0.3]
    assert (plain["epochs"], plain["best_epoch"], plain["lr_dropped_at"]) == (4, 1, None)
    assert plain["lr"] == pytest.approx(1e-3)
    # Epoch 3 waits the second epoch since epoch 1: back to epoch 1 at 3e-4; epoch 4 is better,
    # epochs 5 and 6 are not: stop after epoch 6.
    assert (dropped["epochs"], dropped["best_epoch"], dropped["lr_dropped_at"]) == (7, 4, 3)
    assert dropped["stopped"] == "early_stopping" and dropped["lr"] == pytest.approx(3e-4)
    with pytest.raises(ValueError, match=r"lr_drop must be in \[0, 1\), got 1.5"):
        TrainConfig(lr_drop=1.5)


def test_human_noise_perturbs_the_training_inputs_alone(tmp_path, monkeypatch):
    """`human_noise`: the observed joints of each training batch get Gaussian noise of that
    standard deviation; the targets and the validation pass see the clean windows. Two runs of
    one seed draw the same batches, so their difference is the noise."""
    import model.train as train_module
    from capture.synth.synthesize import synthesize_dataset

    data = synthesize_dataset(tmp_path / "data", n_takes=4, seed=5, workers=2).parent
    small = {"human_channels": 8, "object_channels": 8, "fusion_channels": 8, "head_channels": 8}
    real_losses, seen = train_module.losses, {}

    def recording(pred, batch):
        seen[noise].append(
            (torch.is_inference_mode_enabled(), batch["human_in"].clone(), batch["human_out"])
        )
        return real_losses(pred, batch)

    monkeypatch.setattr(train_module, "losses", recording)
    for noise in (0.0, 0.05):
        seen[noise] = []
        config = TrainConfig(max_epochs=1, split="window", human_noise=noise)
        train(Method.HOGCN, data, tmp_path / f"noise{noise}" / "hogcn.pt", config,
              model_config=small, progress=False)  # fmt: skip
    clean, noisy = seen[0.0], seen[0.05]
    assert [c[0] for c in clean] == [n[0] for n in noisy] and any(c[0] for c in clean)
    training = [(c, n) for c, n in zip(clean, noisy, strict=True) if not c[0]]
    diff = torch.cat([(n[1] - c[1]).flatten() for c, n in training])
    assert float(diff.std()) == pytest.approx(0.05, rel=0.05) and abs(float(diff.mean())) < 0.005
    assert all(torch.equal(c[2], n[2]) for c, n in training)  # the targets stay clean
    assert all(torch.equal(c[1], n[1]) for c, n in zip(clean, noisy, strict=True) if c[0])
    with pytest.raises(ValueError, match=r"human_noise must be in \[0, 1\) metres, got -0.1"):
        TrainConfig(human_noise=-0.1)


def test_carried_people_replace_the_chosen_windows_and_leave_the_human_loss_to_the_rest():
    """`carry_person`: a chosen window's observed person is its frame-K pose moved along the
    object centre's path, with a human weight of 0; the others are untouched and weigh 1; and
    the loss's human term ignores the windows that weigh 0."""
    from model.train import carried_people, losses

    g = torch.Generator().manual_seed(3)
    n = 400
    batch = {
        "human_in": torch.randn(n, 3, 10, 21, generator=g),
        "keypoints_in": torch.randn(n, 3, 10, 12, generator=g),
        "human_out": torch.randn(n, 10, 21, 3, generator=g),
        "keypoints_out": torch.randn(n, 10, 12, 3, generator=g),
        "delta": torch.zeros(n, 10, 6), "moving": torch.zeros(n, 10),
    }  # fmt: skip
    torch.manual_seed(0)
    out = carried_people(batch, 0.5)
    chosen = out["human_weight"] == 0
    assert 150 < int(chosen.sum()) < 250 and set(out["human_weight"].tolist()) == {0.0, 1.0}
    assert torch.equal(out["human_in"][~chosen], batch["human_in"][~chosen])
    centre = batch["keypoints_in"][chosen].mean(3, keepdim=True)
    expected = batch["human_in"][chosen][:, :, -1:] + centre - centre[:, :, -1:]
    torch.testing.assert_close(out["human_in"][chosen], expected)
    torch.testing.assert_close(out["human_in"][:, :, -1], batch["human_in"][:, :, -1])
    assert out["keypoints_in"] is batch["keypoints_in"]

    pred = {
        "human": torch.randn(n, 10, 21, 3, generator=g),
        "delta": torch.zeros(n, 10, 6), "moving_logit": torch.zeros(n, 10),
    }  # fmt: skip
    _, logs = losses(pred, out)
    moved = out | {"human_out": torch.where(chosen[:, None, None, None], 10.0, out["human_out"])}
    _, moved_logs = losses(pred, moved)
    assert moved_logs["mpjpe_h"] == pytest.approx(logs["mpjpe_h"], rel=1e-6)
    alone = {k: v[~chosen] for k, v in out.items() if k != "human_weight"}
    _, alone_logs = losses({k: v[~chosen] for k, v in pred.items()}, alone)
    assert logs["mpjpe_h"] == pytest.approx(alone_logs["mpjpe_h"], rel=1e-5)
    with pytest.raises(ValueError, match=r"carry_person must be in \[0, 1\], got 1.5"):
        TrainConfig(carry_person=1.5)


def test_bf16_training_forward_computes_in_bfloat16_and_hands_the_loss_fp32(U):
    """`TrainConfig.precision`: under bf16 the training forward pass runs its convolutions and
    matmuls in bfloat16 (autocast) and returns fp32 predictions near fp32's; fp32 is untouched;
    any other precision is refused, named."""
    from model.train import training_forward

    model = HOGCN(HOGCNConfig(), U).eval()  # eval: no batch-norm statistics change between calls
    human, keypoints, category = _inputs(4)
    batch = {"human_in": human, "keypoints_in": keypoints, "category": category}
    seen = []
    model.object_in.register_forward_hook(lambda m, i, o: seen.append(o.dtype))
    with torch.no_grad():
        plain = model(human, keypoints, None, category)
        fp32 = training_forward(model, batch, "fp32")
        bf16 = training_forward(model, batch, "bf16")
    assert seen == [torch.float32, torch.float32, torch.bfloat16]
    for k in plain:
        assert torch.equal(fp32[k], plain[k]), k
        assert bf16[k].dtype == torch.float32, k
        scale = float(plain[k].abs().max())
        error = float((bf16[k] - plain[k]).abs().max())
        assert 0 < error < 0.05 * scale, (k, error, scale)  # bfloat16 keeps 8 bits of mantissa
    with pytest.raises(ValueError, match=r"precision must be fp32 or bf16, got 'fp16'"):
        TrainConfig(precision="fp16")
