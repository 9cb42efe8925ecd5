"""Table 1's report on hand-made cells: exact means, spreads and the markdown they print."""

from vgsd_ros.evaluation.table1.report import markdown, summarise


def cell(
    method: str, seed: int, coverage: float, distances: tuple[float, float], reproduced: tuple[bool, bool]
) -> dict:
    modes = {
        f"m{i}": {"best_path_distance": d, "skills": [0] if r else []}
        for i, (d, r) in enumerate(zip(distances, reproduced))
    }
    return {
        "cell": {"method": method, "dist": "cardinal", "seed": seed},
        "seconds": 10.0 * (seed + 1),
        "metrics": {"coverage": coverage, "consistency": 1.0, "modes": modes},
    }


def test_summary_is_the_mean_and_spread_over_seeds_and_counts_modes_per_seed():
    results = [
        cell("vgsd", 0, 1.0, (0.1, 0.3), (True, True)),
        cell("vgsd", 1, 0.5, (0.2, 0.6), (True, False)),
        {
            "cell": {"method": "scratch", "dist": "cardinal", "seed": 0},
            "seconds": 5.0,
            "finetune": {"steps_to_success": None, "curve": [[0, 0.0], [500, 0.4]]},
        },
    ]
    table = summarise(results, ["vgsd"], ["cardinal"], [0, 1])
    row = table["rows"]["vgsd"]["cardinal"]
    assert row["coverage"] == {"mean": 0.75, "std": 0.25, "n": 2}
    assert abs(row["path_distance"]["mean"] - 0.3) < 1e-12  # (0.2 + 0.4) / 2: each seed's mean over modes first
    assert row["modes_reproduced"] == [2, 1] and row["modes"] == 2
    assert table["cell_seconds_total"] == 35.0
    assert table["finetune"]["runs"]["scratch"] == [
        {"seed": 0, "steps_to_success": None, "curve": [[0, 0.0], [500, 0.4]]}
    ]

    table.update(cells_missing=[], cells_run_this_call=3, wall_seconds_this_call=12.0, jobs=2)
    text = markdown(table)
    assert "| vgsd | 0.75 ± 0.25 |" in text
    assert "- vgsd: cardinal [2, 1] of 2" in text
    assert "| scratch | never | 0.40 (1 seed) |" in text


def test_cells_scored_with_other_thresholds_are_rescored_from_their_rollouts(tmp_path):
    """A cell whose metrics name thresholds other than today's is scored again from the rollouts
    its .npz kept, each skill's intrinsic reward as it was; a cell scored today is left as it is."""
    import json

    import numpy as np

    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.evaluation import metrics as mt
    from vgsd_ros.evaluation.comparison import prior_bag
    from vgsd_ros.evaluation.table1.report import rescored

    prior = read_prior(prior_bag("cardinal"), topic="joint_states")
    modes = mt.mode_mean_paths(prior.episodes, prior.labels)
    east = modes["cardinal_0"]
    r = np.radians(8.0)  # 8° off its mode: followed it under the old 0.1 m / 0.15 m, not today
    off = east @ np.array([[np.cos(r), np.sin(r)], [-np.sin(r), np.cos(r)]])
    np.savez(tmp_path / "vgsd_cardinal_s0.npz", **{"0": np.stack([east]), "1": np.stack([off])})
    old = {
        "coverage": 0.5,
        "consistency": 1.0,
        "modes": {},
        "path_threshold_m": 0.1,
        "end_threshold_m": 0.15,
        "timed_threshold_m": 0.1,
        "skills": [{"skill": 0, "mean_intrinsic_reward": 1.5}, {"skill": 1, "mean_intrinsic_reward": 0.5}],
    }
    cell = {"cell": {"method": "vgsd", "dist": "cardinal", "seed": 0}, "metrics": old, "seconds": 1.0}
    new = rescored(json.loads(json.dumps(cell)), tmp_path)
    assert new["scored_before"]["path_threshold_m"] == 0.1
    assert [s["mode"] for s in new["metrics"]["skills"]] == ["cardinal_0", None]
    assert new["metrics"]["skills"][0]["mean_intrinsic_reward"] == 1.5
    assert new["metrics"]["coverage"] == 0.25 and new["metrics"]["path_threshold_m"] == mt.PATH_THRESHOLD
    assert rescored(new, tmp_path) == new  # scored today: as it is
