"""The contrastive losses (learning/losses.py)."""

import numpy as np
import pytest
import torch

from vgsd_ros.learning.losses import (
    negatives_only_loss,
    skill_infonce_loss,
    value_infonce_loss,
)


def test_skill_infonce_prefers_consistent_balanced_codes():
    eye = torch.eye(4).repeat(8, 1)  # 32 samples, 4 balanced skills
    no_mask = torch.zeros(32, 32, dtype=torch.bool)
    good = skill_infonce_loss(eye * 0.97 + 0.0075, eye * 0.97 + 0.0075, no_mask)
    collapsed = torch.zeros(32, 4)
    collapsed[:, 0] = 1.0
    bad = skill_infonce_loss(collapsed, collapsed, no_mask)
    assert good < bad
    assert bad == pytest.approx(np.log(32), rel=1e-3)


def test_value_infonce_masks_same_episode_negatives():
    phi = torch.nn.functional.normalize(torch.randn(6, 8), dim=-1)
    same = torch.zeros(6, 6, dtype=torch.bool)
    all_same = torch.ones(6, 6, dtype=torch.bool)
    assert value_infonce_loss(phi, phi, same, 0.1) < np.log(6)
    assert value_infonce_loss(phi, phi, all_same, 0.1) == pytest.approx(0.0, abs=1e-6)


def test_negatives_only_loss_decreases_with_similarity():
    a = torch.nn.functional.normalize(torch.randn(5, 8), dim=-1)
    mask = torch.ones(5, 5, dtype=torch.bool)
    assert negatives_only_loss(a, -a, mask, 0.1) < negatives_only_loss(a, a, mask, 0.1)
