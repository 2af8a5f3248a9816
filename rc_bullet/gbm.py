"""Gradient-boosted trees (LightGBM): fitting, predicting and plain-text models. The only
module that imports LightGBM; Lazy RC's classifiers (:mod:`rc_bullet.lazy`) and PP's
preconditions (:mod:`rc_bullet.preconditions`) fit through it."""

from __future__ import annotations

from typing import Any, Protocol

import lightgbm as lgb
import numpy as np

Model = lgb.Booster


class Trees(Protocol):
    """The tree settings of a config (:class:`~rc_bullet.config.LazyConfig`,
    :class:`~rc_bullet.config.PPConfig`)."""

    @property
    def n_estimators(self) -> int: ...
    @property
    def num_leaves(self) -> int: ...
    @property
    def learning_rate(self) -> float: ...
    @property
    def min_child_samples(self) -> int: ...


def _params(cfg: Trees, seed: int) -> dict[str, Any]:
    return {
        "objective": "binary",
        "num_leaves": cfg.num_leaves,
        "learning_rate": cfg.learning_rate,
        "min_child_samples": cfg.min_child_samples,
        "min_data_in_bin": 1,
        "num_threads": 1,
        "deterministic": True,
        "force_row_wise": True,
        "seed": seed,
        "verbose": -1,
    }


def fit(x: np.ndarray, y: np.ndarray, cfg: Trees, seed: int) -> Model:
    """A binary classifier of ``y`` (0/1) from the rows of ``x``, deterministic per seed."""
    data = lgb.Dataset(x, y.astype(float), params={"verbose": -1, "min_data_in_bin": 1})
    return lgb.train(_params(cfg, seed), data, num_boost_round=cfg.n_estimators)


def predict(model: Model, x: np.ndarray) -> np.ndarray:
    """The model's probabilities for the rows of ``x``, as a float array."""
    return np.asarray(model.predict(x), dtype=float)


def to_text(model: Model) -> str:
    return model.model_to_string()


def from_text(text: str) -> Model:
    return lgb.Booster(model_str=text)


def n_features(model: Model) -> int:
    return int(model.num_feature())
