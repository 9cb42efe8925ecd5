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


def test_pool_workers_end_when_the_parent_is_killed(tmp_path):
    """A bench killed outright leaves no workers going on with its cells."""
    import os
    import signal
    import subprocess
    import sys
    import time

    script = (
        "import time\nfrom vgsd_ros.evaluation.comparison import run_pool\n"
        "if __name__ == '__main__':\n    run_pool(time.sleep, [(60,), (60,)], 2, 'cells', quiet=True)\n"
    )
    (tmp_path / "bench.py").write_text(script)
    parent = subprocess.Popen([sys.executable, str(tmp_path / "bench.py")])
    try:
        workers: list[int] = []
        for _ in range(200):  # the two workers start (spawned: a fresh interpreter each)
            out = subprocess.run(
                ["pgrep", "-P", str(parent.pid), "-f", "spawn_main"], capture_output=True, text=True
            ).stdout
            workers = [int(p) for p in out.split()]
            if len(workers) == 2:
                break
            time.sleep(0.1)
        assert len(workers) == 2
        time.sleep(1.0)  # their initializers have run
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 10
        alive = workers
        while alive and time.monotonic() < deadline:
            time.sleep(0.2)
            alive = [
                p
                for p in workers
                if os.path.exists(f"/proc/{p}") and "Z" not in open(f"/proc/{p}/stat").read().split()[2]
            ]
        assert not alive, f"workers {alive} outlived their parent"
    finally:
        parent.kill()
