"""Every setting is checked once, with its type and range, and the error names the key and where it came from."""

import re

import pytest
from learning_helpers import small_cfg

from vgsd_ros.cli import main
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.config import VGSDConfig, load_config

BAD_SETTINGS = [
    ({"train_steps": -500}, "train_steps must be >= 1, got -500"),
    ({"pretrain_batch": 0}, "pretrain_batch must be >= 1, got 0"),
    ({"hidden": 0}, "hidden must be >= 1, got 0"),
    ({"batch_size": 0}, "batch_size must be >= 1, got 0"),
    ({"train_steps": 100.5}, "train_steps must be a whole number, got 100.5"),
    ({"num_skills": [1, 2]}, "num_skills must be a whole number, got [1, 2]"),
    ({"value_temperature": 0}, "value_temperature must be > 0, got 0.0"),
    ({"lr": float("nan")}, "lr must be > 0, got nan"),
    ({"gamma": 1.5}, "gamma must be in (0, 1], got 1.5"),
    ({"history": "yes"}, "history must be true or false, got 'yes'"),
    ({"joint_names": "root_x"}, "joint_names must be a list of names, got 'root_x'"),
    ({"reward_timing": "later"}, "reward_timing must be one of causal, forward"),
    ({"skill_heads": True}, "unknown parameter 'skill_heads'"),
    ({"seed_frames": -1}, "seed_frames must be >= 0, got -1"),
    ({"encoder": "resnet18"}, "encoder must be efficientnet-lite0 or r3m:PATH, got 'resnet18'"),
    ({"encoder": "r3m:"}, "encoder must be efficientnet-lite0 or r3m:PATH, got 'r3m:'"),
    ({"feature_dim": -1}, "feature_dim must be >= 0, got -1"),
    ({"obs_scaling": "global"}, "obs_scaling must be one of per_dimension, shared"),
]


@pytest.mark.parametrize("override,message", BAD_SETTINGS)
def test_bad_settings_name_the_key(override, message):
    with pytest.raises(ValueError, match="--set: config: " + re.escape(message)):
        load_config(None, override)


def test_kitchen_file_holds_the_video_settings():
    cfg = load_config("config/kitchen.yaml")
    assert (cfg.env, cfg.observation_topic, cfg.encoder) == ("kitchen", "camera/image_raw", "efficientnet-lite0")
    assert cfg.obs_scaling == "shared" and cfg.feature_dim == 64
    assert cfg.augment_views == 8  # skills that survive another camera (docs/kitchen_camera.md)
    assert cfg.demo_bc == 0.005  # the critic's term a quarter of the default beside the imitation (docs/kitchen.md)


def test_whole_floats_are_integers_and_the_file_is_named(tmp_path):
    assert load_config(None, {"train_steps": 1e3}).train_steps == 1000
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**/trainer_node:\n  ros__parameters:\n    hidden: 0\n")
    with pytest.raises(ValueError, match=f"{bad}: config: hidden must be >= 1"):
        load_config(bad)
    bad.write_text("- just\n- a list\n")
    with pytest.raises(ValueError, match="expected a ROS 2 parameter file"):
        load_config(bad)
    bad.write_text("trainer_node: [1, 2]\n")
    with pytest.raises(ValueError, match="trainer_node must hold 'ros__parameters:'"):
        load_config(bad)
    assert VGSDConfig().updated({}).train_steps == VGSDConfig.train_steps


def test_bad_counts_on_the_command_line_are_one_line_errors(tmp_path, capsys, shipped_checkpoint):
    assert (
        main(["eval", "--run", str(shipped_checkpoint), "--out", str(tmp_path / "e"), "--episodes-per-skill", "0"]) == 2
    )
    assert "--episodes-per-skill: expected at least 1, got 0" in capsys.readouterr().err
    assert main(["prior", "pointmass", "--episodes", "-3", "--out", str(tmp_path / "p")]) == 2
    assert "--episodes: expected at least 1, got -3" in capsys.readouterr().err
    assert main(["pretrain", "--prior", "x", "--out", str(tmp_path / "r"), "--set", "num_skills=[1,2]"]) == 2
    assert "num_skills must be a whole number" in capsys.readouterr().err


def test_config_from_ros_parameter_file(tmp_path, repo):
    cfg = load_config(repo / "config" / "pointmass.yaml")
    assert cfg.joint_names == ["root_x", "root_y"]
    f = tmp_path / "c.yaml"
    f.write_text("trainer_node:\n  ros__parameters:\n    num_skills: 5\n    bogus: 1\n")
    with pytest.raises(ValueError, match=r"unknown trainer_node parameters \['bogus'\]"):
        load_config(f)
    assert load_config(None, {"num_skills": 6}).num_skills == 6
    with pytest.raises(ValueError, match="num_skills must be a whole number, got '6'"):
        load_config(None, {"num_skills": "6"})  # typed, not cast: a string is not a count


def test_config_rejects_unknown_choices():
    from vgsd_ros.learning.config import VGSDConfig

    with pytest.raises(ValueError, match="reward_timing must be one of causal, forward"):
        VGSDConfig().updated({"reward_timing": "sideways"})
    with pytest.raises(ValueError, match="skill_relabel must be in"):
        VGSDConfig(skill_relabel=1.5)
    with pytest.raises(ValueError, match="policy_hidden must be >= 0"):
        VGSDConfig(policy_hidden=-1)
    # the DDPG nets take policy_hidden where it is set, the shared hidden width otherwise
    assert VGSDConfig(hidden=64).policy_width == 64 and VGSDConfig(hidden=64, policy_hidden=32).policy_width == 32
    assert VGSDAgent(small_cfg(policy_hidden=16), 2, 2).actor.net[0].out_features == 16


def test_an_exponent_without_a_decimal_point_is_a_number_in_a_parameter_file(tmp_path):
    # PyYAML (YAML 1.1) reads 1e-4 as a string; the config reads it as the number it spells
    path = tmp_path / "params.yaml"
    path.write_text("trainer_node:\n  ros__parameters:\n    lr: 1e-4\n    pretrain_lr: 3.0e-4\n")
    cfg = load_config(path)
    assert cfg.lr == 1e-4 and cfg.pretrain_lr == 3e-4
    with pytest.raises(ValueError, match="lr must be a number, got 'fast'"):
        load_config(None, {"lr": "fast"})
