"""Video priors encoded once: a bag's frames → a feature file that later runs reuse.

The file is keyed by the bag's bytes and by the encoder's identity (network, weights, input
size), so a re-recorded bag or another encoder never reads stale features. It holds the
episodes' features, their labels and stamps: on a hit the bag is not read at all.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vgsd_ros.data.atomic import atomic_write_bytes
from vgsd_ros.data.bag_reader import PriorData

#: N × H × W × 3 uint8 frames → N × D float32 features
Encode = Callable[[np.ndarray], np.ndarray]


def default_cache_dir() -> Path:
    """``$VGSD_CACHE_DIR``, else ``$XDG_CACHE_HOME/vgsd_ros/features`` (``~/.cache/...``)."""
    if os.environ.get("VGSD_CACHE_DIR"):
        return Path(os.environ["VGSD_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "vgsd_ros" / "features"


def hash_file(h: Any, path: Path) -> None:
    """Feed the bytes of ``path`` to ``h`` (a hashlib hash), a megabyte at a time."""
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)


def bag_digest(path: str | Path) -> str:
    """A hash of a bag's files (a bag directory's, or one file's), names and bytes."""
    path = Path(path)
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        hash_file(h, f)
    return h.hexdigest()


def cache_key(bag: str | Path, encoder_identity: str, reading: str) -> str:
    """The feature file's name for ``bag`` through an encoder, read as ``reading`` says (topic, splitting)."""
    h = hashlib.sha256(f"{bag_digest(bag)}|{encoder_identity}|{reading}".encode())
    return h.hexdigest()[:32]


def save_features(path: Path, prior: PriorData, encoder_identity: str) -> None:
    """Write the encoded ``prior`` (its episodes already features) atomically to ``path``."""
    lengths = np.array([len(e) for e in prior.episodes])
    atomic_write_bytes(
        path,
        lambda f: np.savez(
            f,
            features=np.concatenate(prior.episodes).astype(np.float32),
            lengths=lengths,
            labels=np.array(["" if lb is None else lb for lb in prior.labels], dtype=object).astype(str),
            has_label=np.array([lb is not None for lb in prior.labels]),
            stamps=np.concatenate(prior.stamps_ns) if prior.stamps_ns else np.zeros(0, np.int64),
            encoder=np.array(encoder_identity),
            frame_size=np.array(prior.frame_size or (0, 0)),
        ),
    )


def load_features(path: Path, encoder_identity: str) -> PriorData | None:
    """The encoded prior in ``path``; None where the file is missing, unreadable or of another encoder."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["encoder"]) != encoder_identity:
                return None
            cuts = np.cumsum(z["lengths"])[:-1]
            episodes = np.split(z["features"], cuts)
            labels = [str(lb) if has else None for lb, has in zip(z["labels"], z["has_label"])]
            stamps = np.split(z["stamps"], cuts) if len(z["stamps"]) else []
            frame_size = tuple(int(v) for v in z["frame_size"])
    except (OSError, ValueError, KeyError):
        return None
    return PriorData(
        episodes=list(episodes), labels=labels, kind="features", stamps_ns=list(stamps), frame_size=frame_size
    )


def encoded_prior(
    bags: Sequence[str | Path],
    read: Callable[[Path], PriorData],
    encode: Encode,
    encoder_identity: str,
    reading: str,
    cache_dir: Path | None = None,
    log: Callable[[str], None] | None = None,
) -> PriorData:
    """The episodes of ``bags`` as features: each bag's from its feature file where one matches,
    else ``read`` (its video) then ``encode`` (every frame, once) and saved for the next run."""
    cache_dir = default_cache_dir() if cache_dir is None else Path(cache_dir)
    parts: list[PriorData] = []
    for bag in map(Path, bags):
        if not bag.exists():
            raise ValueError(f"bag {bag}: no such file or directory")
        path = cache_dir / f"{cache_key(bag, encoder_identity, reading)}.npz"
        hit = load_features(path, encoder_identity)
        if hit is None:
            video = read(bag)
            if video.kind != "image":
                raise ValueError(f"bag {bag}: holds {video.kind} observations; an encoder reads images")
            features = encode(np.concatenate(video.episodes))
            cuts = np.cumsum([len(e) for e in video.episodes])[:-1]
            hit = PriorData(
                episodes=list(np.split(features, cuts)),
                labels=video.labels,
                kind="features",
                stamps_ns=video.stamps_ns,
                frame_size=video.frame_size,
            )
            save_features(path, hit, encoder_identity)
            if log:
                log(f"encoded {hit.num_frames} frames of {bag} → {path}")
        elif log:
            log(f"features of {bag} from {path}")
        parts.append(hit)
    sizes = {p.frame_size for p in parts}
    if len(sizes) > 1:
        raise ValueError(
            f"prior: the bags' frames differ in size ({sorted(sizes)}); record them with the same camera settings"
        )
    return PriorData(
        episodes=[e for p in parts for e in p.episodes],
        labels=[lb for p in parts for lb in p.labels],
        kind="features",
        stamps_ns=[s for p in parts for s in p.stamps_ns],
        frame_size=sizes.pop(),
    )
