import numpy as np
import pytest

from rc_bullet.config import LazyConfig, PPConfig
from rc_bullet.lazy import OptionClassifiers, choose_threshold, precision_recall
from rc_bullet.preconditions import Preconditions


def test_choose_threshold_lowest_that_reaches_precision():
    p = np.array([0.99, 0.95, 0.9, 0.85, 0.8, 0.7, 0.6, 0.5])
    y = np.array([1, 1, 1, 1, 0, 1, 0, 0])
    # >= 0.85: 4/4; >= 0.8: 4/5 = 0.8; >= 0.7: 5/6
    assert choose_threshold(p, y, 0.95, 1, z=0) == 0.85
    assert choose_threshold(p, y, 0.8, 1, z=0) == 0.7
    assert choose_threshold(p, y, 0.95, 5, z=0) is None  # too few predicted positives
    assert choose_threshold(p, y, 0.95, 1) is None  # 4 of 4 is no proof of 95 %


def test_choose_threshold_lower_bound_needs_evidence():
    p = np.linspace(1.0, 0.0, 101)[:-1]
    y = np.ones(100, int)
    y[60] = 0  # one false positive at p = 0.4
    # point estimate: 99 % at the bottom; the bound refuses only a handful of positives
    assert choose_threshold(p, y, 0.95, 1, z=0) == pytest.approx(0.01)
    t = choose_threshold(p, y, 0.95, 1)
    assert t is not None and t < 0.5
    assert choose_threshold(p[:10], y[:10], 0.95, 1) is None


def test_choose_threshold_respects_ties_and_impossible_targets():
    p = np.array([0.9, 0.9, 0.9, 0.2])
    y = np.array([1, 1, 0, 1])
    assert choose_threshold(p, y, 0.95, 1, z=0) is None  # the tie at 0.9 cannot be split
    assert choose_threshold(p, y, 0.6, 1, z=0) == 0.2  # 0.9: 2/3, 0.2: 3/4, the lowest wins
    assert choose_threshold(p, y, 0.6, 5, z=0) is None
    assert choose_threshold(np.array([]), np.array([]), 0.95, 1) is None


def test_precision_recall():
    p, y = np.array([0.9, 0.8, 0.4, 0.3]), np.array([1, 0, 1, 0])
    assert precision_recall(p, y, 0.5) == (0.5, 0.5, 2)
    assert precision_recall(p, y, 0.95) == (0.0, 0.0, 0)


def _fill(clf, n, rng, noise=0.0):
    for _ in range(n):
        x = rng.normal(size=4)
        success = x[0] > 0 if rng.random() >= noise else rng.random() < 0.5
        clf.record(0, x, bool(success), 100)


def test_classifier_becomes_active_on_a_learnable_option():
    cfg = LazyConfig()
    clf = OptionClassifiers(2, cfg, np.random.default_rng(0))
    _fill(clf, 600, np.random.default_rng(1))
    clf.refit()
    st = clf.stats[0]
    assert st.active and st.precision >= cfg.precision and st.calib_precision >= cfg.precision
    assert 0 < st.recall <= 1 and st.outcomes == 600
    assert not clf.stats[1].active  # no outcomes for option 1
    sure = np.array([3.0, 0.0, 0.0, 0.0])
    never = np.array([-3.0, 0.0, 0.0, 0.0])
    rng = np.random.default_rng(2)
    draws = [clf.lazy_success(0, sure, rng) for _ in range(500)]
    assert 0.7 < np.mean(draws) < 0.9  # confident, yet 20 % still run for real
    assert not any(clf.lazy_success(0, never, rng) for _ in range(50))
    assert clf.stats[0].steps_saved == pytest.approx(100.0 * sum(draws))


def test_classifier_stays_off_on_noise_and_small_data():
    clf = OptionClassifiers(1, LazyConfig(), np.random.default_rng(0))
    _fill(clf, 40, np.random.default_rng(1))
    clf.refit()
    assert not clf.stats[0].active  # under min_samples
    noisy = OptionClassifiers(1, LazyConfig(), np.random.default_rng(0))
    _fill(noisy, 600, np.random.default_rng(1), noise=1.0)  # labels are coin flips
    noisy.refit()
    assert not noisy.stats[0].active
    assert not noisy.lazy_success(0, np.zeros(4), np.random.default_rng(0))


def test_classifier_save_load_round_trip(tmp_path):
    clf = OptionClassifiers(1, LazyConfig(), np.random.default_rng(0))
    _fill(clf, 300, np.random.default_rng(1))
    clf.refit()
    clf.save(tmp_path / "lazy")
    back = OptionClassifiers(1, LazyConfig(), np.random.default_rng(99))
    back.load(tmp_path / "lazy")
    assert back.stats[0].threshold == clf.stats[0].threshold
    x = np.array([0.3, 0.1, -0.2, 0.0])
    assert back.probability(0, x) == clf.probability(0, x)
    assert back.rng.random() == clf.rng.random()


def _trajectories(states, skill, run, run_success) -> dict[str, np.ndarray]:
    """A discovery trajectory record of in-skill states only (no skill start states); the
    observations carry nothing (PP fits on the privileged states)."""
    d = len(states[0])
    return {
        "obs": np.zeros((len(states), 2)),
        "state": np.array(states),
        "obs_skill": np.array(skill),
        "obs_run": np.array(run),
        "start_obs": np.zeros((0, 2)),
        "start_state": np.zeros((0, d)),
        "start_skill": np.zeros(0, int),
        "start_run": np.zeros(0, int),
        "run_success": np.asarray(run_success),
    }


def test_preconditions_fit_predict_save_load(tmp_path):
    rng = np.random.default_rng(0)
    runs = 200
    run_success = rng.random(runs) < 0.5
    obs, skill, run = [], [], []
    for r in range(runs):
        for k in range(3):
            for _ in range(4):
                x = rng.normal(size=5)
                x[0] = (1.0 if run_success[r] else -1.0) + 0.3 * rng.normal()
                obs.append(x)
                skill.append(k)
                run.append(r)
    traj = _trajectories(obs, skill, run, run_success)
    pre, report = Preconditions.fit(traj, 3, PPConfig())
    assert all(r["heldout_accuracy"] > 0.9 for r in report)
    good, bad = np.array([1.0, 0, 0, 0, 0]), np.array([-1.0, 0, 0, 0, 0])
    assert pre.predict(good).shape == (3,) and np.all(pre.predict(good) > pre.predict(bad))
    pre.save(tmp_path / "pre")
    back = Preconditions.load(tmp_path / "pre", 3)
    assert np.array_equal(back.predict(good), pre.predict(good))
    with pytest.raises(FileNotFoundError, match="skill3"):
        Preconditions.load(tmp_path / "pre", 4)
    # models fitted on the observation (runs from before the privileged state) are refused
    (tmp_path / "pre" / "inputs.json").unlink()
    with pytest.raises(ValueError, match=r"fitted on the observation.*train the run again"):
        Preconditions.load(tmp_path / "pre", 3)
    # so are trajectories without privileged states
    del traj["state"]
    with pytest.raises(ValueError, match=r"no privileged states.*discover it again"):
        Preconditions.fit(traj, 3, PPConfig())


def test_a_skill_that_never_failed_learns_its_precondition_from_the_earlier_skills():
    # skill 1 only ever started where x[0] > 0 (the plan had made its precondition hold) and
    # then always succeeded; skill 0's states (x[0] < 0) are where it could not yet run
    rng = np.random.default_rng(1)
    obs, skill, run, success = [], [], [], []
    for r in range(120):
        failed_early = r % 3 == 0
        success.append(not failed_early)
        for k in (0,) if failed_early else (0, 1):
            for _ in range(4):
                x = rng.normal(size=3)
                x[0] = (-1.0 if k == 0 else 1.0) + 0.2 * rng.normal()
                obs.append(x)
                skill.append(k)
                run.append(r)
    traj = _trajectories(obs, skill, run, success)
    pre, report = Preconditions.fit(traj, 2, PPConfig())
    assert [r["earlier_as_failures"] for r in report] == [False, True]
    assert report[1]["heldout_accuracy"] > 0.9
    v_before, v_after = pre.predict(np.array([-1.0, 0, 0])), pre.predict(np.array([1.0, 0, 0]))
    assert v_after[1] > 0.5 > v_before[1]
    traj["obs_skill"] = np.zeros_like(traj["obs_skill"])
    traj["run_success"] = np.ones(120, bool)  # one outcome everywhere: nothing to learn
    with pytest.raises(ValueError, match="skill 0: the trajectories hold only one outcome"):
        Preconditions.fit(traj, 2, PPConfig())
