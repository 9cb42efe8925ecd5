"""vgsd finetune-bench: the summary and table on hand-made cells, and one cell end to end."""

import json
from dataclasses import asdict

import pytest

from vgsd_ros.cli import main
from vgsd_ros.evaluation.finetune_bench import (
    QUICK,
    BenchBudget,
    cell_done,
    lowest_after_success,
    markdown,
    mean_steps,
    summarise,
    with_settings,
)


def cell(method: str, seed: int, curve: list, selection: int = 0) -> dict:
    steps = next((s for s, r in curve if r >= 0.8), None)
    return {
        "method": method,
        "seed": seed,
        "seconds": 1.0,
        "code": "x",
        "tasks": {
            "off": {
                "curve": curve,
                "steps_to_success": steps,
                "skill": 3,
                "code": None,
                "first_reward_step": None,
                "selection_steps": selection,
            }
        },
    }


def test_summary_counts_the_skill_choice_and_never_as_the_budget_and_finds_a_collapse():
    budget = BenchBudget(steps=3000)
    cells = [
        cell("vgsd", 1, [[0, 0.0], [1000, 0.9], [2000, 0.5], [3000, 0.9]], 500),
        cell("vgsd", 0, [[0, 0.9], [1000, 1.0], [2000, 1.0], [3000, 1.0]], 500),
        cell("diayn", 0, [[0, 0.0], [2500, 0.0], [3000, 0.9]], 1000),  # past the budget with its choice's steps
        cell("scratch", 0, [[0, 0.0], [1000, 0.1], [2000, 0.3], [3000, 0.4]]),
    ]
    bench = summarise(cells, ["vgsd", "diayn", "scratch"], {"off": "reach:-0.4,0.3"}, budget)
    vgsd = bench["tasks"]["off"]["vgsd"]
    # the skill choice's 500 trial steps come first: every step on the task counts
    assert (
        vgsd["seeds"] == [0, 1]
        and vgsd["steps_to_success"] == [500, 1500]
        and vgsd["finetune_steps_to_success"] == [0, 1000]
    )
    assert vgsd["curves"][1][:2] == [[500, 0.0], [1500, 0.9]] and vgsd["selection_steps"] == [500, 500]
    assert bench["tasks"]["off"]["diayn"]["steps_to_success"] == [None]
    assert vgsd["lowest_after_success"] == [0.9, 0.5]  # seed 1 fell to 0.5 after reaching 0.8
    assert bench["tasks"]["off"]["scratch"]["final_success"] == [0.4]
    assert mean_steps(vgsd["steps_to_success"], 3000) == 1000 and mean_steps([None, 1000], 3000) == 2000
    assert lowest_after_success([[0, 0.1]], 0.8) is None
    text = markdown(bench)
    assert "| vgsd | 500, 1500 | 1000 | 500, 500 | 1.0, 0.9 | 0.9, 0.5 | –, – |" in text
    assert "| scratch | > 3000 | 3000 | 0 | 0.4 | – | – |" in text
    # the means, a row per task
    assert "| task | vgsd | diayn | scratch |" in text and "| `off` | 1000 | 3000 | 3000 |" in text
    assert "| `off` | 500 | 3000 | 3000 |" in text  # and from finetuning's first step


def test_one_cell_runs_end_to_end_and_writes_the_results(tmp_path, capsys):
    out = tmp_path / "bench"
    assert (
        main(
            [
                "finetune-bench",
                "--quick",
                "--methods",
                "gcrl",
                "--tasks",
                "around",
                "--jobs",
                "1",
                "--quiet",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    bench = json.loads((out / "finetune.json").read_text())
    run = bench["tasks"]["around"]["gcrl"]
    assert run["seeds"] == [0] and len(run["curves"][0]) == 3  # steps 0, 50, 100
    skills = out / "finetune" / "skills" / "gcrl_s0" / "model.pt"
    trained_at = skills.stat().st_mtime_ns
    # another phase-3 setting: a new cell, from the skills already trained
    assert (
        main(
            [
                "finetune-bench",
                "--quick",
                "--methods",
                "gcrl",
                "--tasks",
                "around",
                "--jobs",
                "1",
                "--quiet",
                "--out",
                str(out),
                "--set",
                "seed_frames=100",
                "--set",
                "steps=200",
            ]
        )
        == 0
    )
    bench = json.loads((out / "finetune.json").read_text())
    assert bench["budget"]["seed_frames"] == 100 and len(bench["tasks"]["around"]["gcrl"]["curves"][0]) == 5
    assert skills.stat().st_mtime_ns == trained_at
    cell = json.loads((out / "finetune" / "cells" / "gcrl_s0.json").read_text())
    assert cell["train_seconds"] > 0 and cell["skills_code"]
    assert (out / "finetune.png").stat().st_size > 10_000 and "`around`" in (out / "finetune.md").read_text()
    assert main(["finetune-bench", "--quick", "--tasks", "nowhere", "--out", str(out)]) == 2
    assert "unknown ['nowhere']" in capsys.readouterr().err


def test_settings_are_the_budgets_fields_checked_by_the_config():
    assert with_settings(QUICK, {"finetune_seed": "skill_paths", "steps": 400}).finetune_seed == "skill_paths"
    with pytest.raises(ValueError, match="unknown \\['stddev'\\]"):
        with_settings(QUICK, {"stddev": 0.2})
    with pytest.raises(ValueError, match="finetune_seed"):
        with_settings(QUICK, {"finetune_seed": "sometimes"})
    with pytest.raises(ValueError, match="eval_every must be a positive whole number"):
        with_settings(QUICK, {"eval_every": 0})


def test_a_cell_written_before_a_budget_field_existed_counts_where_the_field_is_none(tmp_path):
    budget, tasks = BenchBudget(finetune_actor_lr=None), {"off": "reach:-0.4,0.3"}
    stored = asdict(budget)
    del stored["finetune_actor_lr"]  # the field did not exist when the cell was written
    cell = tmp_path / "vgsd_s0.json"
    cell.write_text(json.dumps({"budget": stored, "tasks": {"off": {"spec": "reach:-0.4,0.3", "selection_steps": 0}}}))
    assert cell_done(cell, budget, tasks)
    assert not cell_done(cell, BenchBudget(finetune_actor_lr=1e-4), tasks)  # a value it was not run with
    assert not cell_done(cell, BenchBudget(finetune_actor_lr=None, steps=100), tasks)
    cell.write_text(json.dumps({"budget": stored, "tasks": {"off": {"spec": "reach:-0.4,0.3"}}}))
    assert not cell_done(cell, budget, tasks)  # from before the skill choice's steps were recorded: run again


def test_the_table_names_a_skill_that_acted_as_a_code_by_its_weights():
    from vgsd_ros.learning.finetune import skill_text

    assert skill_text(3, None) == "3" and skill_text(3, {"3": 1.0}) == "3"  # a plain skill
    assert skill_text(3, {"3": 0.75, "5": 0.75}) == "3×0.75 + 5×0.75"
    assert skill_text(6, {"6": 1.25}) == "6×1.25"  # past the skill's own path
    # as finetune returns it
    assert skill_text(6, {6: 1.0}) == "6" and skill_text(1, {1: 0.75, 6: 0.75}) == "1×0.75 + 6×0.75"


def test_the_benchs_settings_come_from_its_yaml_file_and_bad_ones_name_it(tmp_path, repo):
    from vgsd_ros.evaluation.finetune_bench import FULL, load_budget

    assert load_budget(repo / "config" / "finetune_bench.yaml") == FULL
    assert (FULL.finetune_keep, FULL.finetune_seed, FULL.finetune_stddev) == ("actor", "search", 0.3)
    bad = tmp_path / "bench.yaml"
    bad.write_text("finetune_bench:\n  finetune_actor_lr: -1e-4\n")
    with pytest.raises(ValueError, match=f"{bad}: config: finetune_actor_lr must be >= 0"):
        load_budget(bad)
    bad.write_text("steps: 100\n")
    with pytest.raises(ValueError, match="expected a mapping 'finetune_bench:'"):
        load_budget(bad)


def test_a_cell_written_with_a_budget_field_since_removed_still_counts(tmp_path):
    budget, tasks = BenchBudget(), {"off": "reach:-0.4,0.3"}
    stored = asdict(budget) | {"finetune_seed_frames": 4000}  # a setting that is no more
    cell = tmp_path / "vgsd_s0.json"
    cell.write_text(json.dumps({"budget": stored, "tasks": {"off": {"spec": "reach:-0.4,0.3", "selection_steps": 0}}}))
    assert cell_done(cell, budget, tasks)


def test_a_report_is_written_from_the_cells_there_are(tmp_path):
    """``--report``: nothing runs; the summary holds the cells done with this budget and names
    the missing ones."""
    from vgsd_ros.evaluation.finetune_bench import run_bench

    cells = tmp_path / "finetune" / "cells"
    cells.mkdir(parents=True)
    done = cell("vgsd", 0, [[0, 0.0], [50, 0.9], [100, 1.0]]) | {"budget": asdict(QUICK)}
    done["tasks"]["off"]["spec"] = "reach:-0.4,0.3"
    (cells / "vgsd_s0.json").write_text(json.dumps(done))
    tasks = {"off": "reach:-0.4,0.3"}
    bench = run_bench(tmp_path, ["vgsd", "scratch"], [0, 1], QUICK, tasks, quiet=True, report_only=True)
    assert bench["cells_missing"] == ["vgsd_s1", "scratch_s0", "scratch_s1"] and bench["cells_run_this_call"] == 0
    assert list(bench["tasks"]["off"]) == ["vgsd"] and bench["tasks"]["off"]["vgsd"]["steps_to_success"] == [50]
    assert (tmp_path / "finetune.md").is_file()
    with pytest.raises(ValueError, match="no cells with this budget"):
        run_bench(tmp_path / "empty", ["vgsd"], [0], QUICK, tasks, quiet=True, report_only=True)
