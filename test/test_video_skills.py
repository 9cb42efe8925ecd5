"""`vgsd pretrain` on a video-only bag and `vgsd skills` on episodes it never saw, end to end."""

import json

import numpy as np
import pytest

from msg_adapters import array_to_compressed, array_to_image
from vgsd_ros.cli import main
from vgsd_ros.data.bag_writer import BagWriter


def behaviour(kind: str, seed: int, T: int = 8) -> np.ndarray:
    """A square sliding right along the top (``right``) or down the right-hand side (``down``)
    of a dark 48 × 48 field; by seed, its start jittered by a pixel or two and the field's shade."""
    rng = np.random.default_rng(seed)
    out = np.full((T, 48, 48, 3), rng.integers(10, 30), np.uint8)
    dx, dy = rng.integers(0, 3, 2)
    for t in range(T):
        x, y = (2 + dx + 4 * t, 2 + dy) if kind == "right" else (34 + dx, 2 + dy + 4 * t)
        out[t, y : y + 10, x : x + 10] = (230, 200, 60) if kind == "right" else (60, 120, 230)
    return out


def write_video_bag(path, seeds, compressed: bool, storage: str = "mcap"):
    """Camera images and episode markers only: no joint_states (a video has none)."""
    t = 0
    with BagWriter(path, storage) as bag:
        for seed in seeds:
            for kind in ("right", "down"):
                t += 2_000_000_000
                bag.write("/episode", bag.types.String(data=kind), t)
                for f in behaviour(kind, seed):
                    t += 80_000_000
                    msg = (
                        array_to_compressed(f, bag.types, fmt="jpeg", stamp_ns=t)
                        if compressed
                        else array_to_image(f, bag.types, stamp_ns=t)
                    )
                    bag.write("/camera/image_raw", msg, t)
    return path


@pytest.mark.xdist_group("video_skills_run")
def test_pretrain_on_video_then_skills_of_unseen_episodes(tmp_path, capsys, video_skills_run, monkeypatch):
    run, _ = video_skills_run  # `vgsd pretrain --config config/kitchen.yaml` on a video-only JPEG bag
    meta = json.loads((run / "run.json").read_text())
    assert meta["observation"] == "features" and meta["encoder"].startswith("efficientnet-lite0|")
    cache = run.parent / "cache"
    assert len(list(cache.glob("*.npz"))) >= 1  # the prior, encoded once
    before = len(list(cache.glob("*.npz")))
    monkeypatch.setenv("VGSD_CACHE_DIR", str(cache))

    unseen = write_video_bag(tmp_path / "unseen", range(100, 103), compressed=False, storage="sqlite3")
    out = tmp_path / "skills.json"
    assert main(["skills", "--run", str(run), "--prior", str(unseen), "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    assert [e["label"] for e in report["episodes"]] == ["right", "down"] * 3
    assert all(0 < e["share"] <= 1 for e in report["episodes"])
    # the two behaviours fall on two skills, each episode on its behaviour's
    assert report["purity"] == 1.0 and report["own_skill"] == ["down", "right"]
    assert report["tasks"]["right"]["skill"] != report["tasks"]["down"]["skill"]
    assert "purity 1.00; 2 of 2 labels on a skill of their own" in capsys.readouterr().out
    assert len(list(cache.glob("*.npz"))) == before + 1  # the unseen bag's features, kept too


def test_skills_errors_name_the_input(tmp_path, capsys):
    assert (
        main(
            [
                "skills",
                "--run",
                str(tmp_path / "none"),
                "--prior",
                str(tmp_path / "bag"),
                "--out",
                str(tmp_path / "s.json"),
            ]
        )
        == 2
    )
    assert "no model.pt there" in capsys.readouterr().err


def test_pretraining_sees_the_prior_through_other_cameras(tmp_path, monkeypatch):
    """``augment_views``: copies of the prior's features, each episode through its own random
    look, encoded once and cached; another seed draws other looks."""
    from vgsd_ros.learning.config import load_config
    from vgsd_ros.pipeline import load_prior_for, prior_through_other_cameras

    monkeypatch.setenv("VGSD_CACHE_DIR", str(tmp_path / "cache"))
    prior = write_video_bag(tmp_path / "prior", range(2), compressed=False)
    cfg = load_config("config/kitchen.yaml", {"augment_views": 2, "augment_shift": 3})
    recorded = np.concatenate(load_prior_for(cfg, [prior]).episodes)
    views = [np.concatenate(v.episodes) for v in prior_through_other_cameras(cfg, [prior])]
    assert len(views) == 2 and all(v.shape == recorded.shape for v in views)
    moved = [np.linalg.norm(v - recorded, axis=1).mean() / np.linalg.norm(recorded, axis=1).mean() for v in views]
    assert all(m > 0.01 for m in moved) and not np.allclose(views[0], views[1])
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 3  # the recording and each view, once
    again = [np.concatenate(v.episodes) for v in prior_through_other_cameras(cfg, [prior])]
    np.testing.assert_array_equal(again[0], views[0])
    reseeded = prior_through_other_cameras(cfg.updated({"seed": 1}), [prior])
    assert not np.allclose(np.concatenate(reseeded[0].episodes), views[0])


def test_other_cameras_need_a_video_prior(tmp_path, capsys):
    bag = tmp_path / "prior"
    assert main(["prior", "pointmass", "--episodes", "4", "--out", str(bag)]) == 0
    args = ["pretrain", "--prior", str(bag), "--out", str(tmp_path / "run"), "--set", "augment_views=2", "--quiet"]
    assert main(args) == 2
    assert "augment_views: a prior of state observations has no camera to vary" in capsys.readouterr().err


@pytest.mark.xdist_group("video_skills_run")
def test_skills_of_video_from_another_camera_centred_on_the_prior(tmp_path, monkeypatch, video_skills_run):
    """``vgsd skills --centre-video``: the video's features moved so their mean is the prior's."""
    from vgsd_ros.data.camera_look import CameraLook
    from vgsd_ros.pipeline import skills_run

    run, _ = video_skills_run
    monkeypatch.setenv("VGSD_CACHE_DIR", str(tmp_path / "cache"))
    look = CameraLook(shift=(1, 1), gain=(1.1, 1.0, 0.9), exposure=0.7)
    t = 0
    with BagWriter(tmp_path / "other", "mcap") as bag:
        for seed in range(100, 103):
            for kind in ("right", "down"):
                t += 2_000_000_000
                bag.write("/episode", bag.types.String(data=kind), t)
                for f in look(behaviour(kind, seed)):
                    t += 80_000_000
                    bag.write("/camera/image_raw", array_to_image(f, bag.types, stamp_ns=t), t)
    out = tmp_path / "skills.json"
    args = ["skills", "--run", str(run), "--prior", str(tmp_path / "other"), "--out", str(out), "--centre-video"]
    assert main(args) == 0
    report = json.loads(out.read_text())
    assert report["centre_video"] is True and report["purity"] == 1.0 and report["own_skill"] == ["down", "right"]
    plain = skills_run(run, [tmp_path / "other"])
    assert plain["centre_video"] is False and len(plain["episodes"]) == 6
