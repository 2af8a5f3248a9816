"""PP's preconditions: per skill k, V_k(s) = P(the plan suffix from k succeeds | s), fit once
on the states the discovery runs visited during skill k, labelled with their run's outcome,
then frozen (LightGBM, through :mod:`rc_bullet.gbm`). They reward PP's primitives
(:class:`rc_bullet.envs.StateValue`) and choose the plan suffix it runs at the end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rc_bullet import gbm
from rc_bullet.config import PPConfig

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

    def __init__(self, models: list[gbm.Model]) -> None:
        self.models = models

    @classmethod
    def fit(
        cls, traj: dict[str, np.ndarray], n_skills: int, cfg: PPConfig, seed: int = 0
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
        held = np.random.default_rng(seed).random(len(traj["run_success"])) < cfg.heldout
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
            model = gbm.fit(obs[fit], label[fit], cfg, seed)
            acc = (
                float(np.mean((gbm.predict(model, obs[test]) >= 0.5) == label[test]))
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
        return np.array([float(gbm.predict(m, x)[0]) for m in self.models])

    def save(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        for k, m in enumerate(self.models):
            (directory / f"skill{k}.txt").write_text(gbm.to_text(m))
        inputs = {"inputs": PRECONDITION_INPUTS, "features": gbm.n_features(self.models[0])}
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
            models.append(gbm.from_text(f.read_text()))
        return cls(models)


__all__ = ["PRECONDITION_INPUTS", "Preconditions", "precondition_samples"]
