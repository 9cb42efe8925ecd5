"""The vgsd command end to end on a tiny budget: prior bag → pretrain → train → eval."""

import json
import shutil

import numpy as np
import pytest
import torch

from vgsd_ros.cli import main
from vgsd_ros.data.bag_reader import read_prior
from vgsd_ros.learning.checkpoint import load_checkpoint


def test_prior_pretrain_train_eval(tmp_path, capsys):
    bag = tmp_path / "prior"
    assert (
        main(["prior", "pointmass", "--dist", "cardinal", "--episodes", "8", "--out", str(bag), "--storage", "sqlite3"])
        == 0
    )
    run = tmp_path / "run"
    tiny = [
        "--set",
        "pretrain_steps=20",
        "--set",
        "train_steps=200",
        "--set",
        "seed_frames=100",
        "--set",
        "num_skills=4",
    ]
    assert main(["pretrain", "--prior", str(bag), "--out", str(run), "--quiet", *tiny]) == 0
    assert (run / "model.pt").is_file() and (run / "config.yaml").is_file() and list((run / "tb").iterdir())
    before = (run / "model.pt").read_bytes()
    assert main(["pretrain", "--prior", str(bag), "--out", str(run), "--quiet", *tiny]) == 2  # a run is there
    assert "a run is there already" in capsys.readouterr().err and (run / "model.pt").read_bytes() == before
    assert main(["train", "--run", str(run), "--quiet"]) == 0
    _, meta = load_checkpoint(run)
    assert meta["env_steps"] == 200 and meta["phase"] == "train"
    out = tmp_path / "eval"
    assert main(["eval", "--run", str(run), "--out", str(out), "--episodes-per-skill", "2"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["modes"]) == {"cardinal_0", "cardinal_90", "cardinal_180", "cardinal_270"}
    agent, _ = load_checkpoint(run)  # the skills the model found in the prior, at most K = 4
    assert [s["skill"] for s in metrics["skills"]] == agent.live_skills and 1 <= len(agent.live_skills) <= 4
    assert metrics["coverage"] == sum(bool(m["skills"]) for m in metrics["modes"].values()) / 4
    assert (out / "trajectories.png").stat().st_size > 10_000
    rollouts = read_prior(out / "rollouts")
    assert rollouts.labels == [f"skill:{z}" for z in agent.live_skills for _ in range(2)]
    assert all(len(e) == 51 for e in rollouts.episodes)
    assert all(np.linalg.norm(e[0]) <= 0.015 for e in rollouts.episodes)  # each from a reset at the origin
    # an eval replaces its own earlier output, never a folder it did not write
    assert main(["eval", "--run", str(run), "--out", str(out), "--episodes-per-skill", "1"]) == 0
    foreign = tmp_path / "foreign"
    (foreign / "rollouts").mkdir(parents=True)
    (foreign / "rollouts" / "keep.txt").write_text("mine")
    assert main(["eval", "--run", str(run), "--out", str(foreign)]) == 2
    assert (
        "rollouts there were not written by 'vgsd eval'" in capsys.readouterr().err
        and (foreign / "rollouts" / "keep.txt").exists()
    )
    # nor a user's own metrics.json or plot, even beside a rollouts folder of the right shape
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "metrics.json").write_text('{"mine": true}')
    shutil.copytree(out / "rollouts", mine / "rollouts")
    assert main(["eval", "--run", str(run), "--out", str(mine)]) == 2
    assert "metrics.json, rollouts there were not written" in capsys.readouterr().err
    assert json.loads((mine / "metrics.json").read_text()) == {"mine": True} and (mine / "rollouts").is_dir()


def test_train_reads_phase_2_settings_from_the_run(tmp_path, capsys):
    bag = tmp_path / "prior"
    assert main(["prior", "pointmass", "--dist", "diagonal", "--episodes", "4", "--out", str(bag)]) == 0
    run = tmp_path / "run"
    tiny = ["--set", "pretrain_steps=5", "--set", "seed_frames=50", "--set", "num_skills=2"]
    assert main(["pretrain", "--prior", str(bag), "--out", str(run), "--quiet", *tiny]) == 0
    config = run / "config.yaml"
    # an edited setting applies; a missing one (an older run's file) keeps the checkpoint's value
    lines = config.read_text().replace("demo_bc: 1.0", "demo_bc: 0.5").splitlines()
    config.write_text("\n".join(line for line in lines if "skill_relabel" not in line) + "\n")
    assert main(["train", "--run", str(run), "--quiet", "--set", "train_steps=100"]) == 0
    agent, meta = load_checkpoint(run)
    assert meta["env_steps"] == 100 and agent.cfg.train_steps == 100 and agent.cfg.demo_bc == 0.5
    assert main(["train", "--run", str(run), "--quiet", "--set", "num_skills=3"]) == 2
    assert "num_skills is 2 there, 3 in the config" in capsys.readouterr().err
    assert load_checkpoint(run)[1]["env_steps"] == 100  # the failed call lost nothing
    # eval's --set changes the rollouts, not the run
    assert (
        main(
            [
                "eval",
                "--run",
                str(run),
                "--out",
                str(tmp_path / "e"),
                "--episodes-per-skill",
                "1",
                "--set",
                "stddev_final=0.3",
            ]
        )
        == 0
    )
    assert load_checkpoint(run)[0].cfg.stddev_final == 0.1
    assert main(["eval", "--run", str(run), "--out", str(tmp_path / "e"), "--set", "act_by=lookahead"]) == 2
    assert "unknown parameter 'act_by'" in capsys.readouterr().err


class _Payload:
    """Pickles to a call of ``os.system``: what a checkpoint must never run when read."""

    def __reduce__(self):
        import os

        return (os.system, ("touch ran_code_from_a_checkpoint",))


def test_a_checkpoint_loads_as_data_only(tmp_path, monkeypatch, shipped_checkpoint):
    import torch

    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "model.pt"
    torch.save({"state_dict": {}, "config": {}, "meta": _Payload()}, bad)
    with pytest.raises(ValueError, match=f"checkpoint {bad}: not a vgsd_ros model"):
        load_checkpoint(bad)
    assert not (tmp_path / "ran_code_from_a_checkpoint").exists()
    load_checkpoint(shipped_checkpoint)  # the shipped one is data


def test_errors_are_one_line_messages(tmp_path, capsys):
    assert main(["eval", "--run", str(tmp_path / "none"), "--out", str(tmp_path / "e")]) == 2
    assert "no model.pt" in capsys.readouterr().err
    assert main(["pretrain", "--prior", str(tmp_path / "missing"), "--out", str(tmp_path / "r"), "--quiet"]) == 2
    assert "no such file" in capsys.readouterr().err


def test_finetune_leaves_the_run_and_writes_its_own(tmp_path, shipped_checkpoint, capsys):
    before = (shipped_checkpoint / "model.pt").read_bytes()
    out = tmp_path / "ft"
    assert (
        main(
            [
                "finetune",
                "--run",
                str(shipped_checkpoint),
                "--task",
                "reach:0,0.8",
                "--steps",
                "100",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    result = json.loads((out / "finetune.json").read_text())
    assert result["task"] == "reach:0,0.8" and [s for s, _ in result["curve"]] == [0, 100]
    agent, meta = load_checkpoint(out)
    assert (
        meta["phase"] == "finetune"
        and meta["finetune_skill"] == result["skill"]
        and meta["pretrained_run"] == str(shipped_checkpoint)
    )
    # 100 steps are inside the critic's warm-up: the actor is the pretrained one, the critic not
    pretrained, _ = load_checkpoint(shipped_checkpoint)
    assert 100 < agent.cfg.finetune_critic_warmup
    for name, net in (("actor", agent.ddpg.actor), ("critic", agent.ddpg.critic)):
        before_w = dict(getattr(pretrained.ddpg, name).named_parameters())
        same = all(torch.equal(p, before_w[k]) for k, p in net.named_parameters())
        assert same == (name == "actor"), name
    assert (out / "finetune.png").stat().st_size > 5_000
    assert (shipped_checkpoint / "model.pt").read_bytes() == before
    assert main(["finetune", "--run", str(shipped_checkpoint), "--task", "reach:north", "--out", str(out)]) == 2
    assert "expected 'reach:X,Y'" in capsys.readouterr().err


def test_finetune_takes_the_benchs_phase3_settings_and_refuses_others(tmp_path, shipped_checkpoint, capsys):
    from vgsd_ros.evaluation.finetune_bench import FULL

    out = tmp_path / "ft"
    assert (
        main(
            [
                "finetune",
                "--run",
                str(shipped_checkpoint),
                "--task",
                "reach:0.57,0.57",
                "--steps",
                "200",
                "--out",
                str(out),
                "--quiet",
                "--bench-settings",
                "--set",
                "seed_frames=100",
            ]
        )
        == 0
    )
    result = json.loads((out / "finetune.json").read_text())
    # the seed phase's one skill episode tried the first code of the search: the chosen skill itself
    assert result["code"] == {str(result["skill"]): 1.0}
    agent, meta = load_checkpoint(out)
    assert meta["finetune_settings"] == FULL.phase3() | {"seed_frames": 100}
    assert agent.cfg.finetune_seed == "search" and agent.cfg.finetune_keep == "actor"
    assert f"finetuned skill {result['skill']} on reach:0.57,0.57" in capsys.readouterr().out
    assert (
        main(
            [
                "finetune",
                "--run",
                str(shipped_checkpoint),
                "--task",
                "reach:0,0.8",
                "--out",
                str(out),
                "--set",
                "hidden=3",
            ]
        )
        == 2
    )
    assert "not phase 3's" in capsys.readouterr().err
    assert (
        main(
            [
                "finetune",
                "--run",
                str(shipped_checkpoint),
                "--task",
                "reach:0,0.8",
                "--out",
                str(out),
                "--set",
                "finetune_seed=often",
            ]
        )
        == 2
    )
    assert "finetune_seed" in capsys.readouterr().err


@pytest.mark.slow
def test_table1_quick_runs_every_cell_and_resumes(tmp_path, capsys):
    # every method and ablation on the finetuning's prior: the other priors are only other data for
    # the same code (the report's columns are tested on hand-made cells, test/evaluation/test_table1_report.py)
    out = tmp_path / "t1"
    DISTRIBUTIONS = ["cardinal"]
    assert (
        main(["table1", "--quick", "--out", str(out), "--jobs", "2", "--quiet", "--dists", ",".join(DISTRIBUTIONS)])
        == 0
    )
    table = json.loads((out / "table1.json").read_text())
    from vgsd_ros.evaluation.table1 import ABLATIONS, METHODS

    assert table["methods"] == list(METHODS) + list(ABLATIONS) and table["distributions"] == DISTRIBUTIONS
    assert table["cells_run_this_call"] == (len(METHODS) + len(ABLATIONS)) * len(DISTRIBUTIONS) + 1  # + scratch
    for m in table["methods"]:
        for d in DISTRIBUTIONS:
            cell = table["rows"][m][d]
            saved = json.loads((out / "table1" / "cells" / f"{m}_{d}_s0.json").read_text())["metrics"]
            # the table's coverage is the cell's: the fraction of the prior's modes some skill reached
            assert cell["coverage"]["n"] == 1 and cell["coverage"]["mean"] == pytest.approx(saved["coverage"])
            assert saved["coverage"] == pytest.approx(
                sum(1 for mode in saved["modes"].values() if mode["skills"]) / len(saved["modes"])
            )
    assert set(table["finetune"]["runs"]) == {"vgsd", "diayn", "scratch"}
    md = (out / "table1.md").read_text()
    assert "| vgsd |" in md and "cardinal" in md and "finetuning on `reach:0,0.8`" in md
    assert (out / "table1.png").stat().st_size > 20_000
    assert (out / "table1_ablations.png").is_file() and (out / "table1_finetune.png").is_file()
    # a second call finds every cell done with this budget and only rewrites the table
    assert (
        main(["table1", "--quick", "--out", str(out), "--quiet", "--methods", "vgsd,gcrl", "--dists", "cardinal"]) == 0
    )
    assert json.loads((out / "table1.json").read_text())["cells_run_this_call"] == 0
    # --report writes the table from the cells there are, naming the ones still missing
    assert (
        main(
            [
                "table1",
                "--quick",
                "--out",
                str(out),
                "--quiet",
                "--report",
                "--seeds",
                "2",
                "--dists",
                "cardinal",
                "--methods",
                "vgsd",
            ]
        )
        == 0
    )
    assert json.loads((out / "table1.json").read_text())["cells_missing"] == ["vgsd_cardinal_s1", "scratch_cardinal_s1"]
    # no spread of one seed
    assert "(1 seed)" in (out / "table1.md").read_text() and "± 0.00" not in (out / "table1.md").read_text()
    assert main(["table1", "--quick", "--out", str(out), "--methods", "bc"]) == 2
    assert "unknown methods ['bc']" in capsys.readouterr().err


def test_set_reads_values_as_yaml_and_an_exponent_as_a_number():
    from vgsd_ros.cli import parse_overrides

    got = parse_overrides(["lr=1e-4", "stddev=0.2", "history=true", "env=pointmass", "seed=3", "x=2.5E+3"])
    assert got == {"lr": 1e-4, "stddev": 0.2, "history": True, "env": "pointmass", "seed": 3, "x": 2500.0}
    with pytest.raises(ValueError, match="expected KEY=VALUE"):
        parse_overrides(["lr"])
