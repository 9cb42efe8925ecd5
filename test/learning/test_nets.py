"""Shared building blocks (learning/nets.py)."""

import subprocess
import sys

import torch
from torch import nn

from vgsd_ros.learning.nets import FusedAdam, mlp


def test_fused_adam_takes_torch_adams_steps():
    torch.manual_seed(0)
    ours, theirs = mlp(3, 16, 2), mlp(3, 16, 2)
    theirs.load_state_dict(ours.state_dict())
    opt, ref = FusedAdam(ours.parameters(), 1e-2), torch.optim.Adam(theirs.parameters(), lr=1e-2, fused=True)
    for step in range(12):
        if step == 6:  # the learning rate set between steps, as phase 3 sets the actor's
            opt.param_groups[0]["lr"] = ref.param_groups[0]["lr"] = 3e-3
        x = torch.randn(32, 3)
        for net, o in ((ours, opt), (theirs, ref)):
            o.zero_grad(set_to_none=True)
            net(x).pow(2).mean().backward()
            if step % 4 == 3:  # a parameter without a gradient this step is left alone
                next(net.parameters()).grad = None
            o.step()
        for a, b in zip(ours.parameters(), theirs.parameters()):
            torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert len(opt.state) == len(list(ours.parameters()))


def test_zero_grad_keeps_or_drops_the_gradients():
    net = nn.Linear(2, 1)
    opt = FusedAdam(net.parameters(), 1e-3)
    net(torch.ones(1, 2)).sum().backward()
    opt.zero_grad(set_to_none=False)
    assert all(torch.count_nonzero(p.grad) == 0 for p in net.parameters())
    opt.zero_grad()
    assert all(p.grad is None for p in net.parameters())


def test_a_process_that_trains_never_imports_torch_dynamo():
    # a torch.optim optimiser would import it (2-4 s of every training process's start here)
    code = (
        "import sys, numpy as np, torch\n"
        "sys.path.insert(0, 'test')\n"
        "from learning_helpers import small_cfg\n"
        "from vgsd_ros.data.pairs import EpisodeIndex\n"
        "from vgsd_ros.learning.agent import VGSDAgent\n"
        "agent = VGSDAgent(small_cfg(), 2, 2)\n"
        "index = EpisodeIndex([np.linspace([0, 0], [s, 0.5], 20).astype(np.float32) for s in (-0.8, 0.8)])\n"
        "agent.fit_normalizer(index)\n"
        "rng = np.random.default_rng(0)\n"
        "for _ in range(3):\n"
        "    agent.discovery.skill_step(index, rng)\n"
        "print('torch._dynamo' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stderr
