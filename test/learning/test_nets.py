"""Shared building blocks (learning/nets.py)."""

import subprocess
import sys

import torch
from torch import nn

from vgsd_ros.bench import startup_probe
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
    code = startup_probe("build an agent and take a skill step")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stderr
