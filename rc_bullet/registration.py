"""Gymnasium registration of the RC environments (``import rc_bullet`` runs it).

Only entry-point strings are registered, so importing rc_bullet stays light: PyBullet and the
tasks load when an env is made.
"""

from __future__ import annotations

import gymnasium as gym

# the suffix is the task's version (``Task.version``): it changes with the task's dynamics,
# reward or spaces
ENV_IDS: dict[str, str] = {
    "pick-place": "rc_bullet/PickPlaceRecovery-v1",
    "shelf": "rc_bullet/ShelfRecovery-v1",
    "cluttered-shelf": "rc_bullet/ClutteredShelfRecovery-v1",
}


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS` (idempotent)."""
    for task, env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="rc_bullet.envs:RecoveryEnv", kwargs={"task": task})


__all__ = ["ENV_IDS", "register_envs"]
