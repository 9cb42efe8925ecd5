"""Run directories and checkpoints (written atomically: temp file, then rename)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from vgsd_ros.data.atomic import atomic_write_bytes, atomic_write_text
from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.learning.ablations import VGSD_LEARNERS
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.baselines import BASELINES, ScratchDDPG, make_baseline
from vgsd_ros.learning.config import TRAINER_SECTION, VGSDConfig, config_text, read_ros_params, without_retired
from vgsd_ros.learning.finite import NonFiniteError, non_finite_tensors

MODEL_FILE = "model.pt"
CONFIG_FILE = "config.yaml"
META_FILE = "run.json"
#: what a model file holds and how (its settings, its weights' names); a file of another format is refused
CHECKPOINT_FORMAT = 2


def learner_method(learner: nn.Module) -> str:
    """The name a learner is saved under: ``vgsd`` or an ablation's (``VGSD_LEARNERS``), a
    baseline's (``BASELINES``) or ``scratch``."""
    if isinstance(learner, VGSDAgent):
        return learner.method
    if isinstance(learner, ScratchDDPG):
        return "scratch"
    for name, cls in BASELINES.items():
        if type(learner) is cls:
            return name
    raise TypeError(
        f"learner: expected VGSD, scratch or one of the baselines {list(BASELINES)}, got {type(learner).__name__}"
    )


def save_checkpoint(run_dir: str | Path, agent: nn.Module, meta: dict[str, Any]) -> Path:
    """Save a learner's weights (VGSD's or any baseline's) and the run's meta data; the config
    goes beside them."""
    run_dir = Path(run_dir)
    bad = non_finite_tensors(agent.state_dict())
    if bad:
        raise NonFiniteError(f"{run_dir}: not saved: the model's {', '.join(bad[:5])} hold NaN or infinite values")
    payload = {
        "format": CHECKPOINT_FORMAT,
        "method": learner_method(agent),
        "state_dict": agent.state_dict(),
        "config": agent.cfg.to_dict(),
        "obs_dim": agent.obs_dim,
        "reward_dim": getattr(agent, "reward_dim", agent.obs_dim),
        "action_dim": agent.action_dim,
        "meta": meta,
    }
    atomic_write_bytes(run_dir / MODEL_FILE, lambda f: torch.save(payload, f))
    atomic_write_text(run_dir / CONFIG_FILE, config_text(agent.cfg))
    atomic_write_text(run_dir / META_FILE, json.dumps(meta, indent=2))
    remove_leftover_temp_files(run_dir)
    return run_dir / MODEL_FILE


def remove_leftover_temp_files(run_dir: Path) -> list[Path]:
    """Delete the temp files of writes that were killed before their rename (``atomic_write_bytes``
    names them ``.<file><random>.tmp``); the files they were for are whole, old or new."""
    removed = []
    for name in (MODEL_FILE, CONFIG_FILE, META_FILE):
        for tmp in run_dir.glob(f".{name}*.tmp"):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def repair_run_dir(run_dir: Path, meta: dict[str, Any]) -> list[str]:
    """What a killed save left in ``run_dir`` set right before the run goes on: the temp files of
    writes that never finished are deleted, and a ``run.json`` older than its model (the model is
    written first) is rewritten from the model's ``meta``; returns what was done."""
    done = [f"removed {p.name}" for p in remove_leftover_temp_files(run_dir)]
    path = run_dir / META_FILE
    try:
        stale = json.loads(path.read_text()) != json.loads(json.dumps(meta))  # as JSON reads it back
    except (OSError, ValueError):
        stale = True
    if stale:
        atomic_write_text(path, json.dumps(meta, indent=2))
        done.append(f"rewrote {META_FILE} from {MODEL_FILE}")
    return done


def resolve_model_path(checkpoint: str | Path) -> Path:
    """A run directory or a model file, to the model file; a clear error if there is none."""
    p = Path(checkpoint)
    model = p / MODEL_FILE if p.is_dir() else p
    if not model.is_file():
        raise FileNotFoundError(
            f"checkpoint {checkpoint}: no {MODEL_FILE} there (expected a run directory written by 'vgsd "
            "pretrain' or its model file)"
        )
    return model


#: fields that fix the models' shapes or inputs: a checkpoint loads only with its own values
ARCHITECTURE_FIELDS = (
    "env",
    "observation_topic",
    "joint_names",
    "num_skills",
    "hidden",
    "repr_dim",
    "history",
    "reward_horizon",
    "reward_timing",
    "policy_hidden",
    "encoder",
    "encoder_size",
    "feature_dim",
)


def load_checkpoint(
    checkpoint: str | Path, overrides: dict[str, Any] | None = None
) -> tuple[VGSDAgent, dict[str, Any]]:
    """The agent saved in ``checkpoint`` and the run's meta data (the copy inside the model file,
    which is written first: ``run.json`` beside it can lag it after a killed save).

    ``overrides`` change saved hyperparameters (phase 2 settings edited in a run's
    ``config.yaml``); the architecture fields must keep their saved values.
    """
    model, payload, saved = _read_model(checkpoint)
    method = payload["method"]
    if method not in VGSD_LEARNERS:
        raise ValueError(f"checkpoint {model}: holds a {method} learner, not a VGSD agent; load it with load_learner")
    cfg = saved.updated(overrides or {})
    changed = [f for f in ARCHITECTURE_FIELDS if getattr(cfg, f) != getattr(saved, f)]
    if changed:
        raise ValueError(
            f"checkpoint {model}: "
            f"{', '.join(f'{f} is {getattr(saved, f)!r} there, {getattr(cfg, f)!r} in the config' for f in changed)}; "
            "these fix the models' shapes, so change them before 'vgsd pretrain'"
        )
    try:
        agent = VGSD_LEARNERS[method](cfg, payload["obs_dim"], payload["action_dim"], payload["reward_dim"])
        agent.load_state_dict(payload["state_dict"])
    except Exception as exc:
        raise ValueError(f"checkpoint {model}: not a vgsd_ros model ({exc})") from exc
    return _finite(model, agent), dict(payload.get("meta", {}))


def _finite(model: Path, learner: nn.Module) -> nn.Module:
    """``learner``, loaded from ``model``, if every weight is finite; else a NonFiniteError."""
    bad = non_finite_tensors(learner.state_dict())
    if bad:
        raise NonFiniteError(f"checkpoint {model}: {', '.join(bad[:5])} hold NaN or infinite values; not loaded")
    return learner


def _read_model(checkpoint: str | Path) -> tuple[Path, dict[str, Any], VGSDConfig]:
    """The model file of ``checkpoint``, its payload and its saved config."""
    model = resolve_model_path(checkpoint)
    try:
        # data only: a file carrying pickled code fails here instead of running it
        payload = torch.load(model, map_location="cpu", weights_only=True)
        values = dict(payload["config"])
        version = payload.get("format", 1)
    except Exception as exc:  # torch.load raises many types (pickle, zip, key) for a bad file
        # torch's own hint (load it with weights_only=False) would run any code in the file: never repeated
        if "Unsupported global" in str(exc):
            raise ValueError(
                f"checkpoint {model}: not a vgsd_ros model: it holds pickled objects other than tensors and plain "
                "values, which vgsd_ros never loads (they could run code)"
            ) from None
        if "Weights only load failed" in str(exc):
            raise ValueError(
                f"checkpoint {model}: not a vgsd_ros model (not a file of tensors and plain values)"
            ) from None
        raise ValueError(f"checkpoint {model}: not a vgsd_ros model ({exc})") from exc
    if version != CHECKPOINT_FORMAT:
        raise ValueError(
            f"checkpoint {model}: written in checkpoint format {version}, and this version of vgsd_ros reads "
            f"format {CHECKPOINT_FORMAT} only (its settings and weights were renamed); retrain it with 'vgsd "
            "pretrain' and 'vgsd train', or load it with the vgsd_ros release that wrote it"
        )
    try:
        saved = VGSDConfig().updated(without_retired(values))
    except ValueError as exc:
        raise ValueError(f"checkpoint {model}: not a vgsd_ros model ({exc})") from exc
    return model, payload, saved


def load_learner(checkpoint: str | Path) -> tuple[nn.Module, dict[str, Any]]:
    """Any saved learner (VGSD, a baseline, scratch) and the run's meta data, without its prior:
    what a baseline keeps of the prior (GCRL's and DISCERN's goal bank, every normaliser) is in
    its weights."""
    model, payload, cfg = _read_model(checkpoint)
    method = payload["method"]
    if method in VGSD_LEARNERS:
        return load_checkpoint(checkpoint)
    state, obs_dim, action_dim = payload["state_dict"], payload["obs_dim"], payload["action_dim"]
    try:
        if method == "scratch":
            learner = ScratchDDPG(cfg, obs_dim, action_dim)
        else:
            # a stand-in prior of the saved goal bank's size (its values, and everything else a
            # baseline derives from the prior, come with the weights)
            goals = state.get("goals")
            frames = goals.numpy() if goals is not None else np.zeros((2, obs_dim), np.float32)
            learner = make_baseline(method, cfg, EpisodeIndex([frames]), action_dim)
        learner.load_state_dict(state)
    except Exception as exc:
        raise ValueError(f"checkpoint {model}: not a loadable {method} learner ({exc})") from exc
    return _finite(model, learner), dict(payload.get("meta", {}))


def run_settings(run_dir: str | Path) -> dict[str, Any]:
    """The settings written in a run's ``config.yaml`` (none if it has no such file; retired ones
    dropped)."""
    path = Path(run_dir) / CONFIG_FILE
    return without_retired(read_ros_params(path, TRAINER_SECTION)) if path.is_file() else {}
