"""LightGBM models of option success: Lazy RC's precision-thresholded classifiers and PP's
frozen preconditions. The only module that imports LightGBM.

Lazy RC (:class:`OptionClassifiers`): one classifier per nominal option on (observation at
the option's start -> the option succeeded), refit as real outcomes accumulate. Every outcome
is assigned once, at random, to the fit, calibration or confirmation part. The probability
threshold is the lowest one whose precision on the calibration part reaches the target
(:func:`choose_threshold`); the classifier is used only while the confirmation part, which
played no role in the choice, also shows that precision.

PP (:class:`Preconditions`): per skill k, V_k(s) = P(the plan suffix from k succeeds | s),
fit once on the states the discovery runs visited during skill k, labelled with their run's
outcome, then frozen.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import lightgbm as lgb
import numpy as np

from rc_bullet.config import LazyConfig
from rc_bullet.stats import wilson_bounds

FIT, CALIBRATE, CONFIRM = 0, 1, 2


def _params(cfg: LazyConfig, seed: int) -> dict[str, Any]:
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


def _fit(x: np.ndarray, y: np.ndarray, cfg: LazyConfig, seed: int) -> lgb.Booster:
    data = lgb.Dataset(x, y.astype(float), params={"verbose": -1, "min_data_in_bin": 1})
    return lgb.train(_params(cfg, seed), data, num_boost_round=cfg.n_estimators)


def _predict(model: lgb.Booster, x: np.ndarray) -> np.ndarray:
    """The model's probabilities for the rows of ``x``, as a float array."""
    return np.asarray(model.predict(x), dtype=float)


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
        self.models: list[lgb.Booster | None] = [None] * n_options
        self.stats = [OptionStats() for _ in range(n_options)]
        self._fitted_at = [0] * n_options

    @property
    def n_options(self) -> int:
        return len(self.models)

    def probability(self, option: int, obs: np.ndarray) -> float:
        model = self.models[option]
        if model is None:
            return 0.0
        return float(_predict(model, np.asarray(obs, dtype=float).reshape(1, -1))[0])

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
            model = _fit(x[fit], y[fit], cfg, self.seed)
            self.models[k] = model
            cal, con = part == CALIBRATE, part == CONFIRM
            t = choose_threshold(
                _predict(model, x[cal]), y[cal], cfg.precision, cfg.min_predicted, cfg.threshold_z
            )
            if t is None:
                continue
            st.threshold = t
            st.calib_precision, _, _ = precision_recall(_predict(model, x[cal]), y[cal], t)
            st.precision, st.recall, n_pred = precision_recall(_predict(model, x[con]), y[con], t)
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
        with np.load(path.with_suffix(".npz")) as z:
            for k in range(self.n_options):
                self._x[k] = list(z[f"x{k}"])
                self._y[k] = z[f"y{k}"].tolist()
                self._part[k] = z[f"part{k}"].tolist()
                self._steps[k] = z[f"steps{k}"].tolist()
        state = json.loads(path.with_suffix(".json").read_text())
        self.stats = [OptionStats(**s) for s in state["stats"]]
        self.rng.bit_generator.state = state["rng"]
        self._fitted_at = [0] * self.n_options
        self.refit()


PRECONDITION_INPUTS = "privileged_state"  # what PP's models read: Task.privileged_state


def precondition_samples(
    traj: dict[str, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What PP's preconditions learn from, in a dataset's trajectories: every recorded and
    skill-start privileged state, its skill index, its run and the run's success (0/1)."""
    if "state" not in traj:
        raise ValueError(
            "the failure dataset's trajectories have no privileged states ('state'), which"
            " PP's preconditions learn from: it predates them; discover it again"
        )
    states = np.concatenate([traj["state"], traj["start_state"]])
    skill = np.concatenate([traj["obs_skill"], traj["start_skill"]])
    run = np.concatenate([traj["obs_run"], traj["start_run"]])
    return states, skill, run, traj["run_success"][run].astype(int)


class Preconditions:
    """PP's frozen per-skill success models (an :class:`rc_bullet.envs.StateValue`)."""

    def __init__(self, models: list[lgb.Booster]) -> None:
        self.models = models

    @classmethod
    def fit(
        cls, traj: dict[str, np.ndarray], n_skills: int, cfg: LazyConfig, seed: int = 0
    ) -> tuple[Preconditions, list[dict[str, float]]]:
        """Fit V_k on the discovery trajectories; returns the models and, per skill, the
        sample counts and the accuracy on a held-out fifth of the runs.

        V_k learns from the privileged states (``Task.privileged_state``: the observation plus
        the target's true pose, as the authors' value functions read the true state) of skill
        k, labelled with the run's success. Where those
        hold one outcome only (every run that reached skill k succeeded: pick-place's GoToGoal
        and Place), it also learns from the states of the skills before k as failures (the
        plan had not yet made k's precondition hold there), so that it separates the states
        from which the suffix can succeed; the report says so (``"earlier_as_failures"``).
        """
        obs, skill, run, run_label = precondition_samples(traj)
        held = np.random.default_rng(seed).random(len(traj["run_success"])) < 0.2
        models, report = [], []
        for k in range(n_skills):
            sel, label = skill == k, run_label
            earlier = len(set(label[sel].tolist())) < 2
            if earlier:
                sel = skill <= k
                label = np.where(skill == k, run_label, 0)
            if len(set(label[sel].tolist())) < 2:
                raise ValueError(
                    f"skill {k}: the trajectories hold only one outcome, also with the earlier"
                    " skills' states; discover more runs"
                )
            fit = sel & ~held[run]
            test = sel & held[run]
            model = _fit(obs[fit], label[fit], cfg, seed)
            acc = (
                float(np.mean((_predict(model, obs[test]) >= 0.5) == label[test]))
                if test.any()
                else float("nan")
            )
            models.append(model)
            report.append(
                {
                    "samples": int(sel.sum()),
                    "positives": int(label[sel].sum()),
                    "heldout_accuracy": acc,
                    "earlier_as_failures": earlier,
                }
            )
        return cls(models), report

    def predict(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=float).reshape(1, -1)
        return np.array([float(_predict(m, x)[0]) for m in self.models])

    def save(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        for k, m in enumerate(self.models):
            (directory / f"skill{k}.txt").write_text(m.model_to_string())
        inputs = {"inputs": PRECONDITION_INPUTS, "features": self.models[0].num_feature()}
        (directory / "inputs.json").write_text(json.dumps(inputs))

    @classmethod
    def load(cls, directory: Path, n_skills: int) -> Preconditions:
        meta = directory / "inputs.json"
        inputs = json.loads(meta.read_text()).get("inputs") if meta.exists() else "observation"
        if inputs != PRECONDITION_INPUTS:
            raise ValueError(
                f"{directory}: PP preconditions fitted on the {inputs}, not the"
                f" {PRECONDITION_INPUTS} (runs from before the privileged state fitted them on the"
                " policy's observation); train the run again"
            )
        models = []
        for k in range(n_skills):
            f = directory / f"skill{k}.txt"
            if not f.exists():
                raise FileNotFoundError(f"{f}: PP precondition model missing")
            models.append(lgb.Booster(model_str=f.read_text()))
        return cls(models)


__all__ = [
    "OptionClassifiers",
    "OptionStats",
    "Preconditions",
    "choose_threshold",
    "lower_bound",
    "precision_recall",
]
