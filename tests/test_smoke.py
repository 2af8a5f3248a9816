"""End-to-end: the README's demo pipeline at a tiny size (slow: run with -m slow)."""

import pytest

from rc_bullet.cli import main


@pytest.mark.slow
def test_demo_pipeline_end_to_end(tmp_path, capsys):
    rc = main(["demo", "--out", str(tmp_path), "--failures", "12", "--timesteps", "3000",
               "--episodes", "10"])  # fmt: skip
    assert rc == 0
    out = capsys.readouterr().out
    assert "| shelf |" in out and "Nom+RC" in out
    for f in ("table1.md", "table1.csv", "curves_shelf.png", "options_shelf.png"):
        assert (tmp_path / "report" / f).exists()
