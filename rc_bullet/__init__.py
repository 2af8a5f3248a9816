"""rc_bullet: RecoveryChaining for model-based manipulation, in PyBullet."""

__version__ = "0.1.0"
