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
    with pytest.raises(SystemExit) as stop:  # argparse: one line naming the flag
        cli.main(argv)
    assert stop.value.code == 2
    assert "argument --episodes: must be >= 1" in capsys.readouterr().err


def test_render_a_recovery_labels_the_failure_and_the_actions(datasets, tmp_path, capsys):

    from rc_bullet.config import PPOConfig, TrainConfig
    from rc_bullet.evaluate import evaluate
    from rc_bullet.train import train

    run = tmp_path / "rc"
    cfg = TrainConfig(task="shelf", method="rc", failures=str(datasets["shelf"]), timesteps=256,
                      eval_every=10_000, checkpoint_every=10_000,
                      ppo=PPOConfig(n_envs=2, n_steps=4, batch_size=8, n_epochs=2))  # fmt: skip
    train(cfg, run, progress=False)
    ev = evaluate("shelf", [run], 6, seed=3, save=False)["runs"][0]["failures_detail"][0]
    argv = ["render", "--task", "shelf", "--seed", "3", "--episode", str(ev["episode"]),
            "--policy", str(run), "--every", "6"]  # fmt: skip
    assert cli.main([*argv, "--out", str(tmp_path / "r.gif")]) == 0
    out = capsys.readouterr().out
    assert f"episode {ev['episode']}: {ev['failure']}, then " in out  # the same failure
    assert ("not recovered" in out) == (not ev["recovered"])  # and the same outcome
    with Image.open(tmp_path / "r.gif") as im:
        assert im.n_frames > 20
    assert cli.main([*argv, "--out", str(tmp_path / "r.png")]) == 0
    with Image.open(tmp_path / "r.png") as im:
        assert im.size == (3 * 400, 3 * 300)  # a 3 x 3 contact sheet
