"""Training: the loss of the paper's Eq. 1, Adam, early stopping on validation, resumable.

L = λ1 (Σ_t (ĉ_t − c_t)² + ‖Δ̂_t − Δ_t‖ + Σ_p ‖p̂ − p‖) + λ2 Σ_x ‖x̂ − x‖, λ1 = 1.0, λ2 = 0.5,
with ĉ the predicted probability, p̂ the keypoints moved by Δ̂ (model.geometry.apply_delta) and
x the joints; sums are taken as means (a scale the learning rate absorbs).

A run writes, beside its checkpoint PATH: PATH's folder `<stem>.run/` with `log.csv` (one row
an epoch), `loss.png`, and `last.pt` (model and optimiser, to resume from).
"""

import csv
import hashlib
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from capture.files import replacing
from capture.objects import Category
from capture.windows import MANIFEST, Split, SplitMode, load_windows, split_windows
from descriptors import cache
from model.geometry import apply_delta
from model.hogcn import HOGCN
from model.methods import Method, build
from model.prepare import Prepared, prepare
from model.runtime import Backend, OnnxRunner, TorchRunner, resolve

LAMBDA_1, LAMBDA_2 = 1.0, 0.5
CHECKPOINT_VERSION = 1
# Model configuration fields that became the default after checkpoints were saved without them
# (and trained with them off), per method: such a checkpoint loads with them off.
ADDED_FIELDS = {m.value: {"input_norm": False} for m in Method if m.graph_network} | {
    Method.CTE.value: {"input_norm": False, "velocity_inputs": False},
    Method.CAHMP.value: {
        "velocity_inputs": False,
        "first_frame_head": False,
        "later_frame_head": False,
    },
}
PRECISIONS = {"fp32": torch.float32, "bf16": torch.bfloat16}  # TrainConfig.precision
VAL_BATCH = 256  # validation's batch size: no gradients to keep, so larger than training's


@dataclass(frozen=True)
class TrainConfig:
    lr: float = 1e-3  # the paper's
    batch_size: int = 32  # the paper's
    max_epochs: int = 40
    patience: int = 4  # epochs without a better validation loss before stopping
    # 0: stop then. Else the first time, go back to the best weights, multiply the learning
    # rate by this and go on until `patience` epochs without a better one again.
    lr_drop: float = 0.3
    # Standard deviation (m) of Gaussian noise added to every observed joint in every frame of
    # a training batch (not validation): 0 leaves the inputs as they are. Not the paper's; a
    # test of whether the object head leans on fine cues of the synthetic people (README,
    # "Results").
    human_noise: float = 0.0
    # Share of the windows of each training batch whose observed person is replaced by the
    # frame-K pose carried along the object's path (`model.probe`'s "carried": no walking, no
    # sway); the human term of the loss skips them, their future being a real one. Not the
    # paper's; a test of whether the object head can be made to read the object's motion
    # rather than the person's (README, "Results").
    carry_person: float = 0.0
    # The training forward pass in fp32, or under bf16 autocast (matmuls and convolutions in
    # bfloat16, batch norms, the loss, the weights and Adam in fp32): on a CPU with AVX-512 BF16
    # a step takes about a tenth less, epoch for epoch as accurate (README, "Training time").
    # Validation, checkpoints and serving stay fp32 either way.
    precision: str = "fp32"
    max_minutes: float = 60.0
    seed: int = 0
    device: str = "auto"
    threads: int = 0  # torch threads; 0 leaves torch's default
    split: str = "take"  # take (the project's default) or window (the paper's)
    # A category (`Category` value) whose windows stay out of training and validation, so that
    # `hogcn eval --hold-out` can test on a category the model has never seen; "" keeps all.
    # Not the paper's protocol: a test of whether the physics in U carries to a new category
    # (README, "Results").
    hold_out: str = ""

    def __post_init__(self) -> None:
        if not (0 < self.lr < 1):
            raise ValueError(f"TrainConfig.lr must be in (0, 1), got {self.lr!r}")
        if self.batch_size < 1 or self.max_epochs < 1 or self.patience < 1:
            raise ValueError(
                f"TrainConfig batch_size, max_epochs and patience must be positive: {self!r}"
            )
        if not 0 <= self.human_noise < 1:
            raise ValueError(
                f"TrainConfig.human_noise must be in [0, 1) metres, got {self.human_noise!r}"
            )
        if not 0 <= self.carry_person <= 1:
            raise ValueError(
                f"TrainConfig.carry_person must be in [0, 1], got {self.carry_person!r}"
            )
        if not 0 <= self.lr_drop < 1:
            raise ValueError(f"TrainConfig.lr_drop must be in [0, 1), got {self.lr_drop!r}")
        if self.split not in ("take", "window"):
            raise ValueError(f"TrainConfig.split must be take or window, got {self.split!r}")
        object.__setattr__(self, "hold_out", str(self.hold_out))  # a plain str in checkpoints
        if self.hold_out and self.hold_out not in {c.value for c in Category}:
            raise ValueError(
                f"TrainConfig.hold_out must be a category ({', '.join(c.value for c in Category)}) "
                f"or empty, got {self.hold_out!r}"
            )
        if self.precision not in PRECISIONS:
            raise ValueError(
                f"TrainConfig.precision must be {' or '.join(PRECISIONS)}, got {self.precision!r}"
            )
        if self.device not in ("auto", "cpu", "cuda"):
            raise ValueError(f"TrainConfig.device must be auto, cpu or cuda, got {self.device!r}")


def losses(
    pred: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]
) -> tuple[torch.Tensor, dict[str, float]]:
    kp_K = batch["keypoints_in"][:, :, -1].transpose(1, 2)  # (N, 12, 3)
    p_hat = apply_delta(kp_K, pred["delta"])  # (N, 10, 12, 3)
    l_c = ((torch.sigmoid(pred["moving_logit"]) - batch["moving"]) ** 2).mean()
    l_delta = (pred["delta"] - batch["delta"]).norm(dim=-1).mean()
    l_p = (p_hat - batch["keypoints_out"]).norm(dim=-1).mean()
    if "human_weight" in batch:  # (N,): windows whose observed person is real count for l_x
        per_window = (pred["human"] - batch["human_out"]).norm(dim=-1).mean((1, 2))
        weight = batch["human_weight"]
        l_x = (per_window * weight).sum() / weight.sum().clamp_min(1.0)
    else:
        l_x = (pred["human"] - batch["human_out"]).norm(dim=-1).mean()
    total = LAMBDA_1 * (l_c + l_delta + l_p) + LAMBDA_2 * l_x
    logs = {
        "loss": total.item(),
        "c": l_c.item(),
        "delta": l_delta.item(),
        "mpjpe_o": l_p.item(),
        "mpjpe_h": l_x.item(),
    }
    return total, logs


def carried_people(batch: dict[str, torch.Tensor], share: float) -> dict[str, torch.Tensor]:
    """`TrainConfig.carry_person`: about `share` of the windows, drawn anew, get their observed
    person replaced by the frame-K pose moved along the object centre's path (frame K kept), and
    a `human_weight` of 0 so that the loss's human term skips them; the rest weigh 1."""
    human, keypoints = batch["human_in"], batch["keypoints_in"]  # (N, 3, T, V)
    centre = keypoints.mean(3, keepdim=True)
    carried = human[:, :, -1:] + (centre - centre[:, :, -1:])
    chosen = torch.rand(len(human), device=human.device) < share
    human = torch.where(chosen[:, None, None, None], carried, human)
    return batch | {"human_in": human, "human_weight": (~chosen).to(human.dtype)}


def training_forward(model, batch: dict[str, torch.Tensor], precision: str = "fp32", **kwargs):
    """The model's predictions for a training batch, in `TrainConfig.precision`; fp32 out.
    `kwargs` go to the model (`hogcn bench train`: the HO-GCN layouts)."""
    with torch.autocast(
        batch["human_in"].device.type, dtype=PRECISIONS[precision], enabled=precision != "fp32"
    ):
        pred = model(batch["human_in"], batch["keypoints_in"], None, batch["category"], **kwargs)
    return {k: v.float() for k, v in pred.items()}


def adam(model: torch.nn.Module, lr: float) -> torch.optim.Adam:
    """The paper's optimiser. Fused: one kernel for all parameters instead of about ten small
    operations per tensor, 0.7 against 4.4 ms a step on 2 cores (README, "The model")."""
    return torch.optim.Adam(model.parameters(), lr=lr, fused=True)


def data_hash(directory: Path) -> str:
    """Hash of a dataset's manifest: the same for the same takes, wherever and whenever made."""
    return hashlib.sha256((Path(directory) / MANIFEST).read_bytes()).hexdigest()[:16]


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' asked for, but torch sees no GPU here")
    return torch.device(name)


def validation_runner(model, device, backend: Backend | str = Backend.AUTO):
    """What runs the validation pass. For the graph networks on a CPU, the path
    `Predictor.load()` serves: ONNX Runtime on an export of the current weights (0.3 s, checked
    against eager), whose pass over the default dataset's validation windows takes about 1.1 s
    with the export, against eager's 1.9 s (README, "The model"). Eager PyTorch on a GPU, for
    C-TE (its eager pass takes less than an export) and CAHMP (whose export runs batches of 256
    slower than eager), and where the export is unavailable or fails its check (said, and
    training goes on)."""
    on_cpu = torch.device(device).type == "cpu"
    if on_cpu and isinstance(model, HOGCN) and resolve(backend) is Backend.ONNX:
        try:
            return OnnxRunner(model)
        except RuntimeError as e:  # the export's probe check: eager is always right
            print(f"validation in eager PyTorch: {e}", flush=True)
    return TorchRunner(model)


@torch.inference_mode()
def evaluate_loss(
    model,
    data: Prepared,
    device,
    batch_size: int = VAL_BATCH,
    backend: Backend | str = Backend.AUTO,
) -> dict[str, float]:
    run = validation_runner(model, device, backend)
    sums: dict[str, float] = {}
    try:
        for start in range(0, len(data), batch_size):
            batch = data.batch(slice(start, start + batch_size))
            if isinstance(run, TorchRunner):
                batch = {k: v.to(device) for k, v in batch.items()}
            pred = run(batch["human_in"], batch["keypoints_in"], batch["category"])
            _, logs = losses(pred, batch)
            n = len(batch["category"])
            for k, v in logs.items():
                sums[k] = sums.get(k, 0.0) + v * n
    finally:
        run.close()
    return {k: v / len(data) for k, v in sums.items()}


def save_checkpoint(
    path: Path, *, model, method: Method, model_config: dict, meta: dict, optimizer=None
) -> None:
    doc = {
        "version": CHECKPOINT_VERSION,
        "method": method.value,
        "model_config": model_config,
        "state_dict": model.state_dict(),
        **meta,
    }
    if optimizer is not None:
        doc["optimizer"] = optimizer.state_dict()
    path.parent.mkdir(parents=True, exist_ok=True)
    with replacing(path) as tmp:
        torch.save(doc, tmp)


def load_checkpoint(path: str | Path) -> dict:
    """A checkpoint's contents; weights only, never arbitrary objects (weights_only=True)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"checkpoint {path} does not exist")
    try:
        doc = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # a truncated file, a pickle with code in it, not a checkpoint at all
        raise ValueError(
            f"checkpoint {path} cannot be loaded safely ({type(e).__name__}: {e})"
        ) from None
    if (
        not isinstance(doc, dict)
        or doc.get("version") != CHECKPOINT_VERSION
        or "state_dict" not in doc
    ):
        raise ValueError(
            f"checkpoint {path} is not a version-{CHECKPOINT_VERSION} checkpoint of this project"
        )
    config = doc.get("model_config")
    if isinstance(config, dict):
        for field, value in ADDED_FIELDS.get(doc.get("method"), {}).items():
            config.setdefault(field, value)
    return doc


def train(
    method: Method,
    data_dir: str | Path,
    out: str | Path,
    config: TrainConfig = TrainConfig(),
    *,
    init: str | Path | None = None,
    model_config: dict | None = None,
    progress: bool = True,
) -> dict:
    """Train `method` on a dataset folder; writes the best checkpoint to `out`. Returns a summary."""
    from tqdm import tqdm

    if not method.learned:
        raise ValueError(f"method {method.value!r} has nothing to train")
    data_dir, out = Path(data_dir), Path(out)
    run_dir = out.with_name(out.stem + ".run")
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    if config.threads:
        torch.set_num_threads(config.threads)
    device = _device(config.device)

    descriptors = cache.load()
    windows = load_windows(data_dir)
    splits = split_windows(windows, SplitMode(config.split))
    if config.hold_out:  # its windows in no split that training sees
        splits = np.where(windows.categories == config.hold_out, None, splits)
    n_train, n_val = int((splits == Split.TRAIN).sum()), int((splits == Split.VAL).sum())
    if n_train == 0 or n_val == 0:
        raise ValueError(
            f"{data_dir}: {n_train} training and {n_val} validation windows with the {config.split}-level "
            "split; need both (a tiny dataset may need the window-level split)"
        )
    train_set = prepare(windows.subset(np.flatnonzero(splits == Split.TRAIN)))
    val_set = prepare(windows.subset(np.flatnonzero(splits == Split.VAL)))

    start_from = None
    if init is not None:  # fine-tuning: the starting checkpoint fixes the architecture
        start_from = load_checkpoint(init)
        if start_from["method"] != method.value:
            raise ValueError(
                f"init checkpoint {init} is a {start_from['method']!r} model; it cannot start a "
                f"{method.value!r} run"
            )
        if start_from.get("descriptor_hash") not in (None, descriptors.hash):
            raise ValueError(
                f"init checkpoint {init} was trained with descriptor cache "
                f"{start_from['descriptor_hash']}, this run has {descriptors.hash}: fine-tune "
                "with the cache the checkpoint was trained with"
            )
        if model_config is not None:
            raise ValueError(
                f"a model configuration was given ({model_config}), but a fine-tuning run "
                f"takes the architecture of its init checkpoint {init}"
            )
        model_config = start_from["model_config"]
    model, cfg_dict = build(method, descriptors, model_config)
    model.to(device)
    optimizer = adam(model, config.lr)
    meta = {
        "data_hash": data_hash(data_dir),
        "descriptor_hash": descriptors.hash,
        "train_config": asdict(config),
        "train_windows": len(train_set),
        "val_windows": len(val_set),
    }
    if start_from is not None:
        meta["init"] = {
            "checkpoint": str(init),
            "data_hash": start_from.get("data_hash"),
            "val_metrics": start_from.get("val_metrics"),
        }
    start_epoch, best, best_epoch, history, dropped_at = 0, math.inf, -1, [], None
    last = run_dir / "last.pt"
    resumed = False
    if last.is_file():  # resume (a fine-tuning run too: its own progress wins over the init)
        doc = load_checkpoint(last)
        if doc.get("model_config") not in (None, cfg_dict):
            raise ValueError(
                f"{last} is a run of another architecture ({doc['model_config']}, this one "
                f"{cfg_dict}); remove {run_dir} or write to another --out"
            )
        if (
            doc["method"] == method.value
            and doc.get("data_hash") == meta["data_hash"]
            and doc.get("init") == meta.get("init")
            and doc.get("train_config", {}).get("hold_out", "") == config.hold_out
        ):
            resumed = True
            model.load_state_dict(doc["state_dict"])
            optimizer.load_state_dict(doc["optimizer"])
            start_epoch, best, best_epoch = (
                doc["epoch"] + 1,
                doc["best_val_loss"],
                doc["best_epoch"],
            )
            history = doc["history"]
            dropped_at = doc.get("lr_dropped_at")
    if start_from is not None and not resumed:
        model.load_state_dict(start_from["state_dict"])
    # Skip the shuffles of epochs already done, so a resumed run sees the same batches.
    for _ in range(start_epoch):
        rng.permutation(len(train_set))

    began = time.perf_counter()
    stopped = "max_epochs"
    for epoch in range(start_epoch, config.max_epochs):
        model.train()
        order = rng.permutation(len(train_set))
        n_batches = math.ceil(len(order) / config.batch_size)
        running: dict[str, float] = {}
        bar = tqdm(
            range(n_batches),
            desc=f"{method.value} epoch {epoch}",
            leave=False,
            disable=not progress,
        )
        for b in bar:
            idx = torch.from_numpy(order[b * config.batch_size : (b + 1) * config.batch_size])
            batch = {k: v.to(device) for k, v in train_set.batch(idx).items()}
            if config.human_noise:
                noisy = batch["human_in"] + config.human_noise * torch.randn_like(batch["human_in"])
                batch = batch | {"human_in": noisy}
            if config.carry_person:
                batch = carried_people(batch, config.carry_person)
            loss, logs = losses(training_forward(model, batch, config.precision), batch)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            for k, v in logs.items():
                running[k] = 0.98 * running.get(k, v) + 0.02 * v
            bar.set_postfix(
                loss=f"{running['loss']:.4f}",
                o=f"{running['mpjpe_o']:.3f}",
                h=f"{running['mpjpe_h']:.3f}",
            )
        val = evaluate_loss(model, val_set, device)
        row = {"epoch": epoch, "seconds": round(time.perf_counter() - began, 1),
               **{f"train_{k}": v for k, v in running.items()}, **{f"val_{k}": v for k, v in val.items()}}  # fmt: skip
        history.append(row)
        if val["loss"] < best:
            best, best_epoch = val["loss"], epoch
            save_checkpoint(out, model=model, method=method, model_config=cfg_dict,
                            meta=meta | {"epoch": epoch, "val_metrics": val})  # fmt: skip
        _write_log(run_dir, history)
        if progress:
            print(f"{method.value} epoch {epoch}: train {running['loss']:.4f} val {val['loss']:.4f} "
                  f"(MPJPE-O {val['mpjpe_o'] * 1000:.1f} mm, MPJPE-H {val['mpjpe_h'] * 1000:.1f} mm)", flush=True)  # fmt: skip
        waited = epoch - (best_epoch if dropped_at is None else max(best_epoch, dropped_at))
        stop = waited >= config.patience
        if stop and config.lr_drop and dropped_at is None:
            model.load_state_dict(load_checkpoint(out)["state_dict"])
            for group in optimizer.param_groups:
                group["lr"] *= config.lr_drop
            dropped_at, stop = epoch, False
            if progress:
                print(f"{method.value}: back to epoch {best_epoch}, learning rate "
                      f"{optimizer.param_groups[0]['lr']:.2g}", flush=True)  # fmt: skip
        save_checkpoint(last, model=model, method=method, model_config=cfg_dict, optimizer=optimizer,
                        meta=meta | {"epoch": epoch, "best_val_loss": best, "best_epoch": best_epoch,
                                     "history": history, "lr_dropped_at": dropped_at})  # fmt: skip
        if stop:
            stopped = "early_stopping"
            break
        if (time.perf_counter() - began) / 60 > config.max_minutes:
            stopped = "max_minutes"
            break
    _plot(run_dir, history)
    return {"method": method.value, "checkpoint": str(out), "best_epoch": best_epoch, "best_val_loss": best,
            "epochs": len(history), "stopped": stopped, "lr_dropped_at": dropped_at, "seconds": round(time.perf_counter() - began, 1),
            "train_windows": len(train_set), "val_windows": len(val_set), "run_dir": str(run_dir)}  # fmt: skip


def _write_log(run_dir: Path, history: list[dict]) -> None:
    with open(run_dir / "log.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(history[-1]))
        w.writeheader()
        w.writerows(history)


def _plot(run_dir: Path, history: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    epochs = [h["epoch"] for h in history]
    ax.plot(epochs, [h["train_loss"] for h in history], label="train (running)")
    ax.plot(epochs, [h["val_loss"] for h in history], label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (Eq. 1)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(run_dir / "loss.png", dpi=90)
    plt.close(fig)
