"""The comparisons' shared learner: the same cell gives the same learner, run after run."""

import torch

from vgsd_ros.evaluation.comparison import prior_bag, trained_learner


def test_a_cell_starts_from_the_same_weights_whatever_ran_before():
    first, _, _ = trained_learner("scratch", 3, {}, prior_bag("cardinal"), threads=1)
    torch.rand(1000)  # another cell's draws in the same process
    again, _, _ = trained_learner("scratch", 3, {}, prior_bag("cardinal"), threads=1)
    other, _, _ = trained_learner("scratch", 4, {}, prior_bag("cardinal"), threads=1)
    for (name, a), b, c in zip(first.state_dict().items(), again.state_dict().values(), other.state_dict().values()):
        assert torch.equal(a, b), name
    assert any(not torch.equal(a, c) for a, c in zip(first.state_dict().values(), other.state_dict().values()))
