"""Shipped files from the source checkout, or from the share directory the ament index names."""

import pytest

from vgsd_ros import paths


def test_shipped_files_come_from_the_checkout_or_the_ament_index(tmp_path, monkeypatch):
    assert paths.shipped_path("config/pointmass.yaml") == paths.PACKAGE_ROOT / "config" / "pointmass.yaml"
    # an installed workspace: share/ament_index/... marks the package, share/vgsd_ros holds its files
    (tmp_path / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (tmp_path / "share" / "ament_index" / "resource_index" / "packages" / "vgsd_ros").write_text("")
    (tmp_path / "share" / "vgsd_ros" / "checkpoints" / "only_installed").mkdir(parents=True)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert (
        paths.shipped_path("checkpoints/only_installed")
        == tmp_path / "share" / "vgsd_ros" / "checkpoints" / "only_installed"
    )
    with pytest.raises(FileNotFoundError, match="nowhere: not found in"):
        paths.shipped_path("nowhere")


def test_a_relative_shipped_path_resolves_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert (
        paths.resolve_shipped("checkpoints/pointmass_cardinal")
        == paths.PACKAGE_ROOT / "checkpoints" / "pointmass_cardinal"
    )
    assert paths.resolve_shipped("runs/mine") == paths.Path("runs/mine")  # not shipped: as given, for the error to name
    (tmp_path / "checkpoints" / "pointmass_cardinal").mkdir(parents=True)
    # the user's own first
    assert paths.resolve_shipped("checkpoints/pointmass_cardinal") == paths.Path("checkpoints/pointmass_cardinal")
