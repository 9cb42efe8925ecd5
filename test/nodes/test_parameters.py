"""Node parameters carry their ranges: a value out of range ends the node with one line naming it."""

import os
import subprocess
import sys

import pytest

CASES = [
    ("sim_node", "rate_hz:=0.0", "parameter rate_hz must be a float in [0.001, 10000]"),
    ("sim_node", "rate_hz:=5", "write it with a decimal point, e.g. rate_hz:=10.0"),
    ("sim_node", "env:=foo", "parameter env must be one of pointmass, kitchen, got 'foo'"),
    ("sim_node", "image_width:=0", "parameter image_width must be a int in [1, 4096]"),
    ("sim_node", "episode_length:=0", "parameter episode_length must be a int in [1, 1e+07]"),
    ("sim_node", "command_timeout_s:=-1.0", "parameter command_timeout_s must be a float in [0.001, 3600]"),
    ("bag_player", "rate:=0.0", "parameter rate must be a float in [0.001, 1e+06]"),
]


@pytest.mark.parametrize("node,param,message", CASES)
def test_out_of_range_parameters_end_the_node_with_one_line(node, param, message, tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", f"vgsd_ros.nodes.{node}", "--ros-args", "-p", param, "-p", f"bag:={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=60,
        env=os.environ.copy(),
    )
    said = done.stdout + done.stderr
    assert done.returncode != 0 and message in said, said
    assert "Traceback" not in said, said


def test_a_parameter_no_node_declares_is_named_in_a_warning(tmp_path):
    # a misspelt hyperparameter would otherwise leave its default in force without a word
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "vgsd_ros.nodes.trainer_node",
            "--ros-args",
            "-p",
            "mode:=bags",
            "-p",
            f"prior_bags:=['{tmp_path / 'missing'}']",
            "-p",
            f"out:={tmp_path / 'run'}",
            "-p",
            "pretrain_stepz:=5",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env=os.environ.copy(),
    )
    said = done.stdout + done.stderr
    assert "parameters ['pretrain_stepz'] are given but trainer_node declares no such parameter" in said, said
    assert "pretrain_steps" in said and done.returncode == 1  # the declared names are listed; the job still ran
