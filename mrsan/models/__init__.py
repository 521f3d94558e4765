"""SB3 features extractors, one per file.

* :mod:`mrsan.models.obs_layout` — helpers that read the observation layout (numpy/gymnasium
  only; the layout is :mod:`mrsan.env.observations`'s);
* :mod:`mrsan.models.ego_features` — the egocentric torch features every actor extractor shares;
* :class:`~mrsan.models.st_transformer.STTransformer` — SAMARL's hybrid spatial-temporal transformer;
* :class:`~mrsan.models.srnn.SRNN` — DS-RNN's structural RNN;
* :class:`~mrsan.models.mlp.MLPExtractor` — flat baseline;
  :class:`~mrsan.models.mlp.GlobalMLPExtractor` — the centralized critic's MLP on ``global``.

The extractor classes are imported lazily, so ``import mrsan.models.obs_layout`` does
not pull in torch.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "STTransformer": "mrsan.models.st_transformer",
    "SRNN": "mrsan.models.srnn",
    "MLPExtractor": "mrsan.models.mlp",
    "GlobalMLPExtractor": "mrsan.models.mlp",
}

#: Config names of the actor extractors.
EXTRACTORS = {"st_transformer": "STTransformer", "srnn": "SRNN", "mlp": "MLPExtractor"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'mrsan.models' has no attribute {name!r}")


def get_extractor_class(name: str) -> type:
    """Extractor class by config name (``st_transformer``, ``srnn``, ``mlp``) or class name."""
    cls_name = EXTRACTORS.get(name, name)
    if cls_name not in _LAZY:
        raise ValueError(f"unknown extractor {name!r}; valid: {sorted(EXTRACTORS)}")
    return __getattr__(cls_name)


__all__ = ["STTransformer", "SRNN", "MLPExtractor", "GlobalMLPExtractor", "EXTRACTORS", "get_extractor_class"]
