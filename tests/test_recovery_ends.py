"""tools/recovery_ends.py: every evaluated failure sorted by how its recovery ended."""

import importlib.util
import json
from pathlib import Path

import pytest

from rc_bullet.skills import PRIMITIVE_NAMES

ROOT = Path(__file__).resolve().parents[1]
ARCHIVE = ROOT / "results" / "cluttered-shelf-v3"


def _tool():
    spec = importlib.util.spec_from_file_location("ends", ROOT / "tools" / "recovery_ends.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _failure(actions, recovered=False):
    return {"episode": 0, "failure": "collision", "recovered": recovered, "actions": actions}


def test_an_episode_ends_by_its_last_action_and_the_budget():
    end_of = _tool().end_of
    option = len(PRIMITIVE_NAMES)  # RC's first option
    assert end_of(_failure([0, 0, option + 2], True), option, 10) == "recovered"
    assert end_of(_failure([0, option]), option, 10) == "option failed"
    assert end_of(_failure([10]), option, 10) == "primitive met a failure"
    assert end_of(_failure([4] * 10), option, 10) == "budget used up"
    # RLR: no options, so its gripper actions (after the primitives) are not options
    assert end_of(_failure([option]), None, 100) == "primitive met a failure"
    assert end_of(_failure([option] * 100), None, 100) == "budget used up"
    with pytest.raises(ValueError, match="no action"):
        end_of(_failure([]), option, 10)


def _run(root, method, seed, details, success_rates, test_success):
    run = root / "shelf" / method / f"seed{seed}"
    run.mkdir(parents=True)
    (run / "result.json").write_text(json.dumps({"complete": True}))
    (run / "config.yaml").write_text("env:\n  max_primitives: 3\n  rlr_max_primitives: 5\n")
    (run / "eval.json").write_text(json.dumps({"failures_detail": details}))
    rows = [{"success_rate": s, "real_success_rate": s} for s in success_rates]
    (run / "progress.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (run / "curve.json").write_text(json.dumps([{"test_success": test_success}]))


def test_rows_count_each_method_over_its_seeds(tmp_path):
    option = len(PRIMITIVE_NAMES)
    _run(tmp_path, "rc", 0, [_failure([option], True), _failure([10])], [0.2, 0.4], 0.5)
    _run(tmp_path, "rc", 1, [_failure([0, 0, 0]), _failure([0, option])], [0.6], 0.0)
    _run(tmp_path, "rlr", 0, [_failure([option] * 5), _failure([option + 1])], [0.0], 0.0)
    tool = _tool()
    rows = {r["method"]: r for r in tool.recovery_ends(tmp_path)}
    rc, rlr = rows["rc"], rows["rlr"]
    assert (rc["seeds"], rc["failures"]) == (2, 4)
    assert [rc[e] for e in tool.ENDS] == [1, 1, 1, 1]
    assert rc["training_success"] == pytest.approx((0.3 + 0.6) / 2)
    assert rc["test_success"] == pytest.approx(0.25)
    # the budget is RLR's own (5), and a gripper action is not an option
    assert [rlr[e] for e in tool.ENDS] == [0, 0, 1, 1]
    table = tool.markdown(list(rows.values()))
    assert (
        "| shelf | RC (n=2) | 4 | 1 (25 %) | 1 (25 %) | 1 (25 %) | 1 (25 %) | 45 % | 25 % |"
        in table
    )


@pytest.mark.skipif(not ARCHIVE.exists(), reason="the archived cluttered-shelf runs")
def test_the_archived_runs_ends_add_up_to_their_evaluations():
    rows = _tool().recovery_ends(ARCHIVE)
    assert {r["method"] for r in rows} == {"rc", "lazy-rc", "pp", "rlr"}
    for r in rows:
        evals = [
            json.loads(p.read_text())
            for p in (ARCHIVE / r["task"] / r["method"]).glob("seed*/eval.json")
        ]
        assert r["failures"] == sum(e["failures"] for e in evals)
        assert r["recovered"] == sum(e["recovered"] for e in evals)
