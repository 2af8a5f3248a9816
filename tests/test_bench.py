"""The benchmarks run and report what they promise (ratios, not timings: no speed is
asserted, the machines are shared)."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _tool(*args: str) -> dict:
    r = subprocess.run(
        [sys.executable, str(ROOT / "tools" / args[0]), *args[1:], "--json"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_bench_reports_the_loop_ratio_the_reset_and_ik():
    res = _tool("bench.py", "--repeats", "12")
    c, r = res["control"], res["reset"]
    assert 0 < c["ratio"] and 0 < c["zero_cost_law_ratio"]
    assert c["law_us_per_physics_step"] > 0 and c["raw_us_per_physics_step"] > 0
    assert r["max_replay_difference"] == 0.0  # a pooled reset is bit-exact
    assert 0.0 <= res["ik"]["ik_success"] <= 1.0


def test_bench_protocol_splits_a_short_run_into_its_parts():
    res = _tool("bench_protocol.py", "--task", "shelf", "--steps", "240", "--failures", "5",
                "--episodes", "4")  # fmt: skip
    shares = res["training_share"]
    assert set(shares) == {"physics", "law", "ppo_updates", "other"}
    assert abs(sum(shares.values()) - 1.0) < 1e-6 and shares["physics"] > 0
    assert res["sim_steps"] >= 240 and res["protocol_h"] > res["protocol_floor_h"] > 0
