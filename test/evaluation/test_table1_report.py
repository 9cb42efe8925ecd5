"""Table 1's report on hand-made cells: exact means, spreads and the markdown they print."""

from vgsd_ros.evaluation.table1.report import markdown, summarise


def cell(method: str, seed: int, coverage: float, distances: tuple[float, float], reproduced: tuple[bool, bool]) -> dict:
    modes = {f"m{i}": {"best_path_distance": d, "skills": [0] if r else []} for i, (d, r) in enumerate(zip(distances, reproduced))}
    return {"cell": {"method": method, "dist": "cardinal", "seed": seed}, "seconds": 10.0 * (seed + 1),
            "metrics": {"coverage": coverage, "consistency": 1.0, "modes": modes}}


def test_summary_is_the_mean_and_spread_over_seeds_and_counts_modes_per_seed():
    results = [cell("vgsd", 0, 1.0, (0.1, 0.3), (True, True)), cell("vgsd", 1, 0.5, (0.2, 0.6), (True, False)),
               {"cell": {"method": "scratch", "dist": "cardinal", "seed": 0}, "seconds": 5.0,
                "finetune": {"steps_to_success": None, "curve": [[0, 0.0], [500, 0.4]]}}]
    table = summarise(results, ["vgsd"], ["cardinal"], [0, 1])
    row = table["rows"]["vgsd"]["cardinal"]
    assert row["coverage"] == {"mean": 0.75, "std": 0.25, "n": 2}
    assert abs(row["path_distance"]["mean"] - 0.3) < 1e-12  # (0.2 + 0.4) / 2: each seed's mean over modes first
    assert row["modes_reproduced"] == [2, 1] and row["modes"] == 2
    assert table["cell_seconds_total"] == 35.0
    assert table["finetune"]["runs"]["scratch"] == [{"seed": 0, "steps_to_success": None, "curve": [[0, 0.0], [500, 0.4]]}]

    table.update(cells_missing=[], cells_run_this_call=3, wall_seconds_this_call=12.0, jobs=2)
    text = markdown(table)
    assert "| vgsd | 0.75 ± 0.25 |" in text
    assert "- vgsd: cardinal [2, 1] of 2" in text
    assert "| scratch | never | 0.40 (1 seed) |" in text
