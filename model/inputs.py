"""What the learned methods share about their inputs: frame-to-frame velocities, input
standardisation, and the check of a yes/no setting.

`Standardise` scales each feature by statistics of the observed frames: the batch's in
training (keeping a running average, as a batch norm does), the running ones in evaluation.
Unlike a batch norm it hands those statistics out, so that a recurrent decoder can scale the
frames it predicts and feeds back by the very statistics its observed frames had.

Shape: features (..., F), statistics (F,).
"""

import torch
from torch import nn


def velocity(x: torch.Tensor, dim: int) -> torch.Tensor:
    """Frame-to-frame differences along `dim` (the frames' axis), the first frame's zero (itself
    less itself, which exports without the shape arithmetic of a zero block)."""
    frames = int(x.shape[dim])
    return x - torch.cat([x.narrow(dim, 0, 1), x.narrow(dim, 0, frames - 1)], dim)


def flag(name: str, value) -> bool:
    """A configuration's yes/no field: True, False, 1 or 0 (what `--set` and JSON give)."""
    if value not in (0, 1):
        raise ValueError(f"{name} must be true or false (1 or 0), got {value!r}")
    return bool(value)


class Standardise(nn.Module):
    def __init__(self, features: int, momentum: float = 0.1, eps: float = 1e-5) -> None:
        super().__init__()
        self.momentum, self.eps = momentum, eps
        self.register_buffer("running_mean", torch.zeros(features))
        self.register_buffer("running_var", torch.ones(features))

    def statistics(self, observed: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and 1/std of each feature over every observed frame of every window (training),
        or the running ones (evaluation)."""
        if not self.training:
            return self.running_mean, torch.rsqrt(self.running_var + self.eps)
        flat = observed.reshape(-1, observed.shape[-1])
        mean, var = flat.mean(0), flat.var(0, unbiased=False)
        with torch.no_grad():
            n = flat.shape[0]
            unbiased = var * (n / max(n - 1, 1))
            self.running_mean.lerp_(mean, self.momentum)
            self.running_var.lerp_(unbiased, self.momentum)
        return mean, torch.rsqrt(var + self.eps)

    @staticmethod
    def scale(x: torch.Tensor, stats: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
        """x scaled by `statistics` (not `apply`: that is nn.Module's, which it would hide)."""
        mean, inv_std = stats
        return (x - mean) * inv_std
