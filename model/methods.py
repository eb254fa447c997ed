"""The compared methods by name (CONVENTIONS.md spells them), and how to build each learned one.

The names are a typed enum at the edges (CLI, API, checkpoints); inside, code calls classes.
"""

from dataclasses import asdict, fields
from enum import StrEnum

import numpy as np
from torch import nn

from capture.objects import Category
from descriptors.cache import DescriptorSet


class Method(StrEnum):
    HOGCN = "hogcn"
    HOGCN_NODESC = "hogcn-nodesc"
    BASEGCN = "basegcn"
    HOGCN_ONEHOT = "hogcn-onehot"
    CTE = "cte"
    CAHMP = "cahmp"
    ZERO_VELOCITY = "zero-velocity"
    CONSTANT_VELOCITY = "constant-velocity"
    DAMPED_VELOCITY = "damped-velocity"

    @property
    def learned(self) -> bool:
        return self not in (Method.ZERO_VELOCITY, Method.CONSTANT_VELOCITY, Method.DAMPED_VELOCITY)

    @property
    def graph_network(self) -> bool:
        """HO-GCN and its variants: one `HOGCN` class, configured by `HOGCNConfig`."""
        return self in (Method.HOGCN, Method.HOGCN_NODESC, Method.BASEGCN, Method.HOGCN_ONEHOT)


def parse_method(name: str) -> Method:
    try:
        return Method(name)
    except ValueError:
        raise ValueError(
            f"method {name!r} is unknown; known: {', '.join(m.value for m in Method)}"
        ) from None


def descriptor_matrix(descriptors: DescriptorSet) -> np.ndarray:
    """(6, 360): U per category in the order of `Category`."""
    return np.stack([descriptors[c].reshape(-1) for c in Category]).astype(np.float32)


def build(
    method: Method, descriptors: DescriptorSet, config: dict | None = None
) -> tuple[nn.Module, dict]:
    """A fresh model and its configuration as a plain dict (what a checkpoint stores)."""
    config = dict(config or {})
    if method.graph_network:
        from model.hogcn import HOGCN, HOGCNConfig

        cfg = _config(HOGCNConfig, method, config | {"variant": method.value})
        return HOGCN(cfg, descriptor_matrix(descriptors)), asdict(cfg) | {
            "variant": cfg.variant.value
        }
    if method is Method.CTE:
        from model.cte import CTE, CTEConfig

        cfg = _config(CTEConfig, method, config)
        return CTE(cfg), asdict(cfg)
    if method is Method.CAHMP:
        from model.cahmp import CAHMP, CAHMPConfig

        cfg = _config(CAHMPConfig, method, config)
        return CAHMP(cfg), asdict(cfg)
    raise ValueError(f"method {method.value!r} is not learned: nothing to build")


def _config(cls, method: Method, config: dict):
    """`cls(**config)`, a field the configuration class lacks named beside the ones it has."""
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(config) - known)
    if unknown:
        raise ValueError(
            f"{method.value} has no model configuration field {', '.join(map(repr, unknown))}; "
            f"its fields: {', '.join(sorted(known - {'variant'}))}"
        )
    return cls(**config)
