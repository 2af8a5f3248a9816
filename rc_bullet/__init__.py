"""rc_bullet: RecoveryChaining for model-based manipulation, in PyBullet."""

from rc_bullet.registration import register_envs

__version__ = "0.2.0"

register_envs()
