"""``--cluster ray``: the comparisons' cells as Ray tasks on a local Ray give the cells the process
pool gives, and bad cluster names or a missing Ray are refused before anything runs."""

import json

import pytest

from vgsd_ros.evaluation.comparison import run_pool
from vgsd_ros.ray_cluster import check_cluster

# one local Ray at a time: under pytest-xdist the Ray tests share a worker
pytestmark = pytest.mark.xdist_group("ray")

#: what differs between two runs of one cell whatever ran it
TIMINGS = {"seconds", "train_seconds", "finetune_seconds", "code"}


def _cells(cell_dir):
    return {
        p.name: {k: v for k, v in json.loads(p.read_text()).items() if k not in TIMINGS}
        for p in cell_dir.glob("*.json")
    }


def test_cluster_names_are_checked():
    check_cluster(None)
    for bad in ("ray:/host:1", "dask", "ray://"):
        with pytest.raises(ValueError, match="--cluster: expected ray"):
            check_cluster(bad)


@pytest.mark.slow
def test_a_table_on_a_local_ray_is_the_process_pools_cell_for_cell(tmp_path, monkeypatch):
    pytest.importorskip("ray", reason="the cluster extra (pip install -e '.[cluster]') is not installed")
    from vgsd_ros.evaluation.table1.cells import QUICK
    from vgsd_ros.evaluation.table1.runner import run_table

    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # one thread in both, as a Ray task has
    # two cells, so the pool runs them in two processes and Ray as two tasks at once
    small = {"methods": ["gcrl"], "dists": ["cardinal"], "seeds": [0, 1], "budget": QUICK, "finetune": False}
    run_table(tmp_path / "pool", jobs=2, quiet=True, **small)
    run_table(tmp_path / "ray", quiet=True, cluster="ray", **small)
    pool, ray = _cells(tmp_path / "pool/table1/cells"), _cells(tmp_path / "ray/table1/cells")
    assert sorted(pool) == sorted(ray) == ["gcrl_cardinal_s0.json", "gcrl_cardinal_s1.json"]
    assert pool == ray

    def table(out):  # all but the line of timings
        return [line for line in (out / "table1.md").read_text().splitlines() if not line.startswith("Cells:")]

    assert table(tmp_path / "ray") == table(tmp_path / "pool")


@pytest.mark.slow
def test_a_failing_cell_on_ray_stops_the_run_with_its_error():
    pytest.importorskip("ray", reason="the cluster extra (pip install -e '.[cluster]') is not installed")
    with pytest.raises(ZeroDivisionError):  # a lambda travels by value, as a cell function by reference
        run_pool(lambda a, b: a / b, [(1, 0), (2, 1)], 2, "cells", quiet=True, cluster="ray")
