"""`vgsd pretrain` on a video-only bag and `vgsd skills` on episodes it never saw, end to end."""

import json

import numpy as np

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
