"""Files written whole or not at all, readable as any other file the user writes."""

import os

import pytest

from vgsd_ros.data.atomic import atomic_write_bytes, atomic_write_text


def test_a_failed_write_leaves_the_old_file_and_no_temp_file(tmp_path):
    path = tmp_path / "model.pt"
    atomic_write_text(path, "old")

    def fail(f):
        f.write(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write_bytes(path, fail)
    assert path.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["model.pt"]


def test_written_files_get_the_users_usual_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "run.json", "{}")
    finally:
        os.umask(mask)
    assert os.stat(tmp_path / "run.json").st_mode & 0o777 == 0o644
