"""Lazy RC's precision-thresholded classifiers of option success (LightGBM, through
:mod:`rc_bullet.gbm`).

Lazy RC (:class:`OptionClassifiers`): one classifier per nominal option on (observation at
the option's start -> the option succeeded), refit as real outcomes accumulate. Every outcome
is assigned once, at random, to the fit, calibration or confirmation part. The probability
threshold is the lowest one whose precision on the calibration part reaches the target
(:func:`choose_threshold`); the classifier is used only while the confirmation part, which
played no role in the choice, also shows that precision.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rc_bullet import gbm
from rc_bullet.config import LazyConfig
from rc_bullet.stats import wilson_bounds

FIT, CALIBRATE, CONFIRM = 0, 1, 2
# the calibration precision is judged by its Wilson lower bound this many standard errors
# down: a few lucky points on a noisy precision curve cannot lower the threshold
THRESHOLD_Z = 1.0


def precision_recall(p: np.ndarray, y: np.ndarray, threshold: float) -> tuple[float, float, int]:
    """Precision and recall of ``p >= threshold`` against labels ``y``, and how many were
    predicted positive (precision is 0 when none are)."""
    pred = p >= threshold
    n_pred = int(pred.sum())
    tp = int(np.sum(pred & (y == 1)))
    pos = int(np.sum(y == 1))
    return (tp / n_pred if n_pred else 0.0), (tp / pos if pos else 0.0), n_pred


def lower_bound(successes: np.ndarray, n: np.ndarray, z: float) -> np.ndarray:
    """Wilson score lower bound of a proportion, ``z`` standard errors down (0: the point
    estimate)."""
    n = np.maximum(np.asarray(n, dtype=float), 1.0)
    return wilson_bounds(np.asarray(successes, dtype=float), n, z)[0]


def choose_threshold(
    p: np.ndarray, y: np.ndarray, precision: float, min_predicted: int, z: float = 1.0
) -> float | None:
    """The lowest threshold t such that ``p >= t`` predicts at least ``min_predicted``
    positives with a precision whose Wilson lower bound (``z`` standard errors) still reaches
    ``precision``; ``None`` if no threshold does. The bound keeps a few lucky points on a
    noisy precision curve from lowering the threshold (``z=0`` uses the point estimate)."""
    p, y = np.asarray(p, dtype=float), np.asarray(y).astype(int)
    order = np.argsort(-p, kind="stable")
    ps, ys = p[order], y[order]
    n = np.arange(1, len(ps) + 1)
    ok = lower_bound(np.cumsum(ys == 1), n, z) >= precision - 1e-12
    ok &= n >= min_predicted
    # a threshold at ps[i] admits every tie, so only the last index of a tie run counts
    ok[:-1] &= ps[1:] != ps[:-1]
    idx = np.nonzero(ok)[0]
    return float(ps[idx[-1]]) if len(idx) else None


@dataclass
class OptionStats:
    """What one option's classifier does (logged every rollout)."""

    outcomes: int = 0
    positives: int = 0
    active: bool = False
    threshold: float | None = None
    calib_precision: float = 0.0
    precision: float = 0.0  # on the confirmation part
    recall: float = 0.0  # on the confirmation part
    queries: int = 0  # times the policy chose this option
    confident: int = 0  # of which the classifier was confident
    lazy: int = 0  # of which the reward was assigned without simulating
    steps_saved: float = 0.0  # control steps not simulated (mean cost of a real success)

    @property
    def hit_rate(self) -> float:
        return self.lazy / self.queries if self.queries else 0.0


class OptionClassifiers:
    """Lazy RC's per-option classifiers (an :class:`rc_bullet.envs.OptionOracle`).

    Args:
        n_options: k, the number of nominal options.
        cfg: thresholds and LightGBM settings.
        rng: draws each outcome's part (fit / calibrate / confirm).
        seed: LightGBM's seed.
    """

    def __init__(
        self, n_options: int, cfg: LazyConfig, rng: np.random.Generator, seed: int = 0
    ) -> None:
        self.cfg, self.rng, self.seed = cfg, rng, seed
        self.real_prob = cfg.real_prob
        self._x: list[list[np.ndarray]] = [[] for _ in range(n_options)]
        self._y: list[list[int]] = [[] for _ in range(n_options)]
        self._part: list[list[int]] = [[] for _ in range(n_options)]
        self._steps: list[list[int]] = [[] for _ in range(n_options)]
        self.models: list[gbm.Model | None] = [None] * n_options
        self.stats = [OptionStats() for _ in range(n_options)]
        self._fitted_at = [0] * n_options

    @property
    def n_options(self) -> int:
        return len(self.models)

    def probability(self, option: int, obs: np.ndarray) -> float:
        model = self.models[option]
        if model is None:
            return 0.0
        return float(gbm.predict(model, np.asarray(obs, dtype=float).reshape(1, -1))[0])

    def lazy_success(self, option: int, obs: np.ndarray, rng: np.random.Generator) -> bool:
        st = self.stats[option]
        st.queries += 1
        if not st.active or st.threshold is None or self.probability(option, obs) < st.threshold:
            return False
        st.confident += 1
        if rng.random() < self.real_prob:
            return False  # the real rollout still runs, to keep the data honest
        st.lazy += 1
        wins = [s for s, y in zip(self._steps[option], self._y[option], strict=True) if y]
        st.steps_saved += float(np.mean(wins)) if wins else 0.0
        return True

    def record(self, option: int, obs: np.ndarray, success: bool, steps: int) -> None:
        h = self.cfg.holdout
        part = int(self.rng.choice(3, p=[1.0 - 2 * h, h, h]))
        self._x[option].append(np.asarray(obs, dtype=float).copy())
        self._y[option].append(int(bool(success)))
        self._part[option].append(part)
        self._steps[option].append(int(steps))

    def refit(self) -> None:
        """Refit every option with new outcomes; re-choose and re-confirm its threshold."""
        cfg = self.cfg
        for k in range(self.n_options):
            n = len(self._y[k])
            st = self.stats[k]
            st.outcomes, st.positives = n, int(sum(self._y[k]))
            if n == self._fitted_at[k]:
                continue
            self._fitted_at[k] = n
            st.active, st.threshold = False, None
            y = np.array(self._y[k])
            part = np.array(self._part[k])
            if n < cfg.min_samples or min(st.positives, n - st.positives) < cfg.min_class:
                continue
            fit = part == FIT
            if len(set(y[fit].tolist())) < 2:
                continue
            x = np.stack(self._x[k])
            model = gbm.fit(x[fit], y[fit], cfg, self.seed)
            self.models[k] = model
            cal, con = part == CALIBRATE, part == CONFIRM
            t = choose_threshold(
                gbm.predict(model, x[cal]), y[cal], cfg.precision, cfg.min_predicted, THRESHOLD_Z
            )
            if t is None:
                continue
            st.threshold = t
            st.calib_precision, _, _ = precision_recall(gbm.predict(model, x[cal]), y[cal], t)
            p_con = gbm.predict(model, x[con])
            st.precision, st.recall, n_pred = precision_recall(p_con, y[con], t)
            st.active = n_pred >= cfg.min_predicted and st.precision >= cfg.precision

    def log(self) -> list[dict[str, Any]]:
        return [{**asdict(s), "hit_rate": s.hit_rate} for s in self.stats]

    # -- resume -----------------------------------------------------------------------------

    def save(self, path: Path) -> None:
        """The outcomes and counters as NPZ + JSON (models are refit from them on load)."""
        arrays: dict[str, Any] = {}  # Any: numpy's stubs misread **arrays as allow_pickle
        for k in range(self.n_options):
            d = self._x[k][0].shape[0] if self._x[k] else 0
            arrays[f"x{k}"] = np.stack(self._x[k]) if self._x[k] else np.zeros((0, d))
            arrays[f"y{k}"] = np.array(self._y[k], dtype=np.int64)
            arrays[f"part{k}"] = np.array(self._part[k], dtype=np.int64)
            arrays[f"steps{k}"] = np.array(self._steps[k], dtype=np.int64)
        with open(path.with_suffix(".npz"), "wb") as fh:
            np.savez(fh, **arrays)
        state = {"stats": [asdict(s) for s in self.stats], "rng": self.rng.bit_generator.state}
        path.with_suffix(".json").write_text(json.dumps(state))

    def load(self, path: Path) -> None:
        """Read back what :meth:`save` wrote; a file that is not that is a ValueError naming
        it (a checkpoint from elsewhere)."""
        try:
            with np.load(path.with_suffix(".npz"), allow_pickle=False) as z:
                for k in range(self.n_options):
                    x, y = z[f"x{k}"], z[f"y{k}"]
                    part, steps = z[f"part{k}"], z[f"steps{k}"]
                    if x.ndim != 2 or not len(x) == len(y) == len(part) == len(steps):
                        raise ValueError(f"option {k}'s arrays do not line up")
                    if x.dtype.kind != "f" or not np.isfinite(x).all():
                        raise ValueError(f"x{k}: not finite floating values")
                    self._x[k], self._y[k] = list(x), y.astype(np.int64).tolist()
                    self._part[k], self._steps[k] = part.tolist(), steps.tolist()
        except (OSError, KeyError, ValueError, zipfile.BadZipFile) as e:
            raise ValueError(f"{path.with_suffix('.npz')}: not Lazy RC's data ({e})") from None
        where = path.with_suffix(".json")
        try:
            state = json.loads(where.read_text())
            self.stats = [OptionStats(**s) for s in state["stats"]]
            if len(self.stats) != self.n_options:
                raise ValueError(f"{len(self.stats)} options' stats, expected {self.n_options}")
            self.rng.bit_generator.state = state["rng"]
        except (OSError, KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{where}: not Lazy RC's counters ({e!r})") from None
        self._fitted_at = [0] * self.n_options
        self.refit()


__all__ = [
    "OptionClassifiers",
    "OptionStats",
    "choose_threshold",
    "lower_bound",
    "precision_recall",
]
