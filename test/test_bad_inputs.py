"""The last bad inputs of a new user's: each a one-line message naming the input, nothing written."""

import pickle

import torch

from vgsd_ros.cli import main


def test_train_refuses_a_step_count_below_one(tmp_path, capsys, shipped_checkpoint):
    assert main(["train", "--run", str(shipped_checkpoint), "--steps", "-1000"]) == 2
    assert "--steps: expected at least 1 more env step, got -1000" in capsys.readouterr().err


def test_a_negative_seed_is_named(tmp_path, capsys):
    assert main(["pretrain", "--prior", "x", "--out", str(tmp_path / "r"), "--set", "seed=-1"]) == 2
    assert "seed must be >= 0, got -1" in capsys.readouterr().err


def test_an_out_that_cannot_be_written_is_one_line(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    out = blocker / "prior"
    assert main(["prior", "pointmass", "--episodes", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vgsd prior: cannot write") and "Traceback" not in err and err.count("\n") == 1


class Payload:
    """Not a tensor: unpickling it is what a checkpoint must never do."""

    def __reduce__(self):
        return (print, ("this ran",))


def test_a_checkpoint_carrying_code_is_refused_without_torchs_hint(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    with open(run / "model.pt", "wb") as f:
        torch.save({"format": 2, "config": {}, "payload": Payload()}, f, pickle_module=pickle)
    assert main(["eval", "--run", str(run), "--out", str(tmp_path / "e")]) == 2
    captured = capsys.readouterr()
    assert "not a vgsd_ros model: it holds pickled objects" in captured.err and "never loads" in captured.err
    assert "weights_only=False" not in captured.err and "this ran" not in captured.out


def test_a_file_that_is_not_a_checkpoint_is_named_without_torchs_hint(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "model.pt").write_bytes(b"garbage")
    assert main(["eval", "--run", str(run), "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    assert "not a vgsd_ros model (not a file of tensors and plain values)" in err and "weights_only" not in err
