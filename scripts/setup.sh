#!/usr/bin/env bash
# Set up vgsd_ros in ./.venv: the CPU build of torch first (so nothing pulls a CUDA build),
# then the package with ROS 2 Jazzy from PyPI wheels, the kitchen's assets, the test tools and Ray
# (the cluster extra, whose tests run here). Safe to rerun.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q torch==2.13.0
.venv/bin/python -m pip install -q -e '.[ros,test,kitchen,cluster]'
echo "vgsd_ros is set up in .venv ($(.venv/bin/python -c 'import torch, mujoco, rclpy; print("torch", torch.__version__, "mujoco", mujoco.__version__)'))"
