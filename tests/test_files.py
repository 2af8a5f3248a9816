"""Files that are never half-written: atomic writes and directories swapped into place."""

import pytest

from rc_bullet.files import assembled_dir, atomic_path, atomic_write, json_digest


def test_atomic_write_replaces_and_leaves_no_temporary(tmp_path):
    f = tmp_path / "a" / "x.json"
    atomic_write(f, b"1")
    atomic_write(f, b"2")
    assert f.read_bytes() == b"2"
    assert sorted(p.name for p in f.parent.iterdir()) == ["x.json"]


def test_assembled_dir_refuses_or_replaces_an_existing_directory(tmp_path):
    out = tmp_path / "ckpt"
    with assembled_dir(out) as tmp:
        (tmp / "v").write_text("1")
    with pytest.raises(OSError), assembled_dir(out) as tmp:
        (tmp / "v").write_text("2")
    assert (out / "v").read_text() == "1"
    with assembled_dir(out, replace=True) as tmp:
        (tmp / "v").write_text("3")
    assert (out / "v").read_text() == "3"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ckpt"]


def test_an_error_while_assembling_keeps_what_was_saved(tmp_path):
    out = tmp_path / "ckpt"
    with assembled_dir(out) as tmp:
        (tmp / "v").write_text("1")
    with pytest.raises(RuntimeError), assembled_dir(out, replace=True) as tmp:
        (tmp / "v").write_text("half")
        raise RuntimeError("interrupted")
    assert (out / "v").read_text() == "1"
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "video.mp4", ".mp4") as f:
        f.write_bytes(b"half")
        raise RuntimeError("interrupted")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ckpt"]


def test_json_digest_ignores_key_order_and_sees_values():
    assert json_digest({"a": 1, "b": 2}, 10) == json_digest({"b": 2, "a": 1}, 10)
    assert json_digest({"a": 1}, 10) != json_digest({"a": 2}, 10)
    assert len(json_digest({}, 12)) == 12
