"""Headless episode pictures."""

import pytest
from PIL import Image

from rc_bullet import cli


def test_render_writes_a_gif_and_a_png(tmp_path, capsys):
    gif = tmp_path / "ep.gif"
    args = ["render", "--task", "shelf", "--seed", "0", "--every", "10"]
    assert cli.main([*args, "--out", str(gif)]) == 0
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames > 10 and im.size == (400, 300)
    png = tmp_path / "ep.png"
    assert cli.main([*args, "--out", str(png)]) == 0
    with Image.open(png) as im:
        assert im.format == "PNG"
    assert "frames ->" in capsys.readouterr().out


def test_render_rejects_unknown_formats_and_config_keys(tmp_path, capsys):
    args = ["render", "--task", "shelf", "--seed", "0", "--every", "50"]
    assert cli.main([*args, "--out", str(tmp_path / "ep.avi")]) == 2
    assert ".avi" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("skills:\n  sped: 0.3\n")
    assert cli.main([*args, "--out", str(tmp_path / "x.gif"), "--config", str(bad)]) == 2
    assert "sped" in capsys.readouterr().err
    assert not (tmp_path / "ep.avi").exists()


@pytest.mark.parametrize("bad", ["--episodes 0", "--episodes -3"])
def test_nominal_rejects_bad_episode_counts(bad, capsys):
    argv = ["nominal", "--task", "shelf", "--seed", "0", *bad.split()]
    assert cli.main(argv) == 2
    assert "episodes" in capsys.readouterr().err
