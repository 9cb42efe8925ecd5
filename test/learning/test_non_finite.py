"""Bad values never become a model: absurd priors, losses that blow up and NaN checkpoints are
one-line errors, and nothing non-finite is saved."""

import numpy as np
import pytest
import torch

from vgsd_ros.cli import main
from vgsd_ros.data.episodes_bag import write_state_episodes
from vgsd_ros.learning.checkpoint import MODEL_FILE, load_checkpoint, save_checkpoint
from vgsd_ros.learning.finite import NonFiniteError, check_finite_metrics


def prior_bag(path, scale=1.0):
    rng = np.random.default_rng(0)
    episodes = [np.cumsum(rng.normal(0, 0.02, (20, 2)), 0) * scale for _ in range(6)]
    return write_state_episodes(path, episodes, ["a"] * 6, ("root_x", "root_y"), 0.1)


TINY = ["--set", "pretrain_steps=20", "--set", "num_skills=2", "--quiet"]


def test_absurd_prior_values_stop_pretraining_with_nothing_saved(tmp_path, capsys):
    bag = prior_bag(tmp_path / "huge", scale=1e300)
    assert main(["pretrain", "--prior", str(bag), "--out", str(tmp_path / "run"), *TINY]) == 2
    err = capsys.readouterr().err
    assert "prior: values that a model cannot hold" in err and "e+299" in err
    assert not (tmp_path / "run" / MODEL_FILE).exists()


def test_a_loss_that_blows_up_names_the_step(tmp_path, capsys):
    bag = prior_bag(tmp_path / "prior")
    # a temperature this small overflows the value model's logits to infinity
    assert (
        main(
            [
                "pretrain",
                "--prior",
                str(bag),
                "--out",
                str(tmp_path / "run"),
                *TINY,
                "--set",
                "value_temperature=1.0e-40",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "pretrain (value model) step 0: value_loss is nan" in err or "value_loss is inf" in err
    assert not (tmp_path / "run" / MODEL_FILE).exists()


def test_nan_weights_are_neither_saved_nor_loaded(tmp_path, shipped_checkpoint):
    agent, meta = load_checkpoint(shipped_checkpoint)
    with torch.no_grad():
        agent.ddpg.actor.parameters().__next__().view(-1)[0] = float("nan")
    with pytest.raises(NonFiniteError, match="not saved"):
        save_checkpoint(tmp_path / "run", agent, meta)
    assert not (tmp_path / "run" / MODEL_FILE).exists()
    payload = torch.load(shipped_checkpoint / MODEL_FILE, weights_only=True)
    key = next(k for k in payload["state_dict"] if k.startswith("value.") and k.endswith("weight"))
    payload["state_dict"][key] = torch.full_like(payload["state_dict"][key], float("nan"))
    (tmp_path / "bad").mkdir()
    torch.save(payload, tmp_path / "bad" / MODEL_FILE)
    with pytest.raises(ValueError, match=f"{key} hold NaN or infinite values; not loaded"):
        load_checkpoint(tmp_path / "bad")


def test_check_finite_metrics():
    check_finite_metrics({"a": 1.0, "b": -3.0}, "train", 5)
    with pytest.raises(NonFiniteError, match="train step 5: b is inf"):
        check_finite_metrics({"a": 1.0, "b": float("inf")}, "train", 5)


def test_eval_refuses_a_prior_of_absurd_values_as_pretrain_does(tmp_path, capsys, shipped_checkpoint):
    bag = prior_bag(tmp_path / "huge", scale=1e300)
    out = tmp_path / "eval"
    assert main(["eval", "--run", str(shipped_checkpoint), "--prior", str(bag), "--out", str(out), "--quiet"]) == 2
    assert "prior: values that a model cannot hold" in capsys.readouterr().err
    assert not (out / "metrics.json").exists()
