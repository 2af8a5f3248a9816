"""Converting runs of rc_bullet 0.1.0: the only code that unpickles.

0.1.0 kept a run's model as Stable-Baselines3's ``model.zip`` and its normalisation as
VecNormalize's ``vecnormalize.pkl``; both unpickle when loaded, so a crafted file runs code.
:func:`convert_run` loads them (only when told that the files are trusted) and writes the
plain formats of :mod:`rc_bullet.policy` beside them, in the run and in its checkpoint; from
then on nothing reads the pickles. ``rc-bullet convert-run RUN --trust-pickle``.
"""

from __future__ import annotations

import functools
from pathlib import Path

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from rc_bullet import rundir
from rc_bullet.policy import Spaces, save_policy


def convert_run(run: str | Path, trust_pickle: bool = False) -> list[Path]:
    """Write ``policy.pth`` and ``normalizer.npz`` (and the checkpoint's ``optimizer.pth``)
    from 0.1.0's pickled files of ``run``; returns the directories converted. Refuses
    unless ``trust_pickle``: loading a pickle runs whatever code it holds."""
    if not trust_pickle:
        raise ValueError(
            "converting a 0.1.0 run unpickles its model.zip and vecnormalize.pkl, which runs "
            "any code they hold: pass trust_pickle (--trust-pickle) only for runs you trust"
        )
    run = Path(run)
    rundir.read_config(run)  # a run directory at all
    done = []
    for where, optimizer in ((run, False), (run / rundir.CHECKPOINT, True)):
        model_file = where / rundir.LEGACY_MODEL
        if not model_file.is_file():
            continue
        model = PPO.load(model_file, device="cpu")
        n_obs = int(model.observation_space.shape[0])  # type: ignore[index]
        n_actions = int(model.action_space.n)  # type: ignore[attr-defined]
        venv = DummyVecEnv([functools.partial(Spaces, n_obs, n_actions)])
        normalizer = VecNormalize.load(str(where / rundir.LEGACY_NORMALIZER), venv)
        save_policy(model, normalizer, where, optimizer=optimizer)
        done.append(where)
    if not done:
        raise FileNotFoundError(f"{run}: no {rundir.LEGACY_MODEL} to convert")
    return done
