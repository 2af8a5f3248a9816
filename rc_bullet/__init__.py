"""rc_bullet: RecoveryChaining for model-based manipulation, in PyBullet."""

__version__ = "0.2.0"

# a robot's runtime-only install has NumPy alone (rc_bullet.runtime): the Gymnasium ids are
# registered only where Gymnasium is
try:
    import gymnasium  # noqa: F401
except ModuleNotFoundError as _e:
    if _e.name != "gymnasium":
        raise
else:
    from rc_bullet.registration import register_envs

    register_envs()
