"""Learning-curve statistics: every run's test-split curve on a common grid, the control
steps a mean curve takes to reach a level, and Lazy RC's saving against RC (the paper's
sample-efficiency measure) with a bootstrap interval over the seeds.

A curve is a run's ``curve.json``: points ``{"sim_steps", "test_success"}``, control steps
simulated so far (lazy rewards cost none) and the deterministic policy's success on the
failure dataset's test split.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def curve_grid(runs: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """Every run's curve interpolated on a common grid of control steps: (grid, values)."""
    end = min(r["curve"][-1]["sim_steps"] for r in runs)
    grid = np.linspace(0, end, 41)
    values = np.stack(
        [
            np.interp(
                grid,
                [p["sim_steps"] for p in r["curve"]],
                [p["test_success"] for p in r["curve"]],
            )
            for r in runs
        ]
    )
    return grid, values


# Levels are means over seeds of test-split scores (steps of 1 / failures in the split, e.g.
# 0.05): two closer than this are the same level, whatever the interpolation's rounding
# (RC's final read on the common grid can sit 2e-5 above the mean of its runs' last scores).
LEVEL_TOLERANCE = 1e-3


def steps_to_reach(grid: np.ndarray, mean: np.ndarray, level: float) -> float | None:
    """First control-step count at which the (interpolated) mean curve reaches ``level``
    (within :data:`LEVEL_TOLERANCE`)."""
    above = np.nonzero(mean >= level - LEVEL_TOLERANCE)[0]
    if not len(above):
        return None
    i = int(above[0])
    if i == 0:
        return float(grid[0])
    x0, x1, y0, y1 = grid[i - 1], grid[i], mean[i - 1], mean[i]
    if y1 <= level or y1 == y0:  # reached within the tolerance at this point, not before it
        return float(x1)
    return float(x0 + (level - y0) / (y1 - y0) * (x1 - x0))


NOTHING_LEARNED = 0.005  # a mean test success below this is no level to reach


BOOTSTRAP_DRAWS = 2000


def _crossings(
    g_rc: np.ndarray, v_rc: np.ndarray, g_lz: np.ndarray, v_lz: np.ndarray
) -> tuple[float, float | None, float | None, float | None]:
    """RC's final mean level, the control steps at which each mean curve first reaches it,
    and Lazy RC's relative saving (None where RC learned nothing or Lazy RC never got
    there)."""
    target = float(v_rc.mean(0)[-1])
    # RC ending at (about) zero leaves no level to reach: any curve "reaches" it at once
    if target < NOTHING_LEARNED:
        return target, None, None, None
    rc_steps = steps_to_reach(g_rc, v_rc.mean(0), target)
    lz_steps = steps_to_reach(g_lz, v_lz.mean(0), target)
    saving = None if lz_steps is None or not rc_steps else 1.0 - lz_steps / rc_steps
    return target, rc_steps, lz_steps, saving


def lazy_savings(
    methods: dict[str, list[dict[str, Any]]], rng: np.random.Generator | None = None
) -> dict[str, Any] | None:
    """Control steps Lazy RC needs to reach RC's final (mean) test-split success, with a
    95 % bootstrap interval of the saving over the seeds (each method's runs resampled with
    replacement, ``BOOTSTRAP_DRAWS`` times, from ``rng``; default seed 0, so a report is
    reproducible)."""
    rc, lazy = methods.get("rc", []), methods.get("lazy-rc", [])
    if not rc or not lazy:
        return None
    g_rc, v_rc = curve_grid(rc)
    g_lz, v_lz = curve_grid(lazy)
    target, rc_steps, lz_steps, saving = _crossings(g_rc, v_rc, g_lz, v_lz)
    interval, unreached = None, None
    if saving is not None and len(rc) + len(lazy) > 2:
        rng = np.random.default_rng(0) if rng is None else rng
        draws = []
        for _ in range(BOOTSTRAP_DRAWS):
            i = rng.integers(0, len(rc), len(rc))
            j = rng.integers(0, len(lazy), len(lazy))
            _, r, _, d = _crossings(g_rc, v_rc[i], g_lz, v_lz[j])
            if r:  # a draw whose RC learned nothing has no level to reach
                draws.append(-np.inf if d is None else d)  # never reached: worst of all
        if draws:
            a = np.asarray(draws)
            lo, hi = np.quantile(a, [0.025, 0.975], method="inverted_cdf")
            bound = [None if np.isinf(x) else float(x) for x in (lo, hi)]
            interval, unreached = (bound[0], bound[1]), float(np.mean(np.isinf(a)))
    return {
        "rc_final_test_success": target,
        "rc_steps": rc_steps,
        "rc_budget": float(g_rc[-1]),
        "lazy_steps": lz_steps,
        "lazy_final_test_success": float(v_lz.mean(0)[-1]),
        # the curves' means over the budget (areas under them / budget): less noisy than a
        # crossing, as each point is one noisy test-split score
        "rc_mean_test_success": float(v_rc.mean()),
        "lazy_mean_test_success": float(v_lz.mean()),
        # both curves judged by the same rule: the first crossing of RC's final level
        "saving": saving,
        # 95 % over seed resamples; a bound of None: Lazy RC's curve never reached the level
        "saving_ci95": interval,
        "saving_unreached": unreached,
    }


__all__ = ["BOOTSTRAP_DRAWS", "curve_grid", "lazy_savings", "steps_to_reach"]
