"""`dmptools train` on the command line, `python -m dmptools`, and data-parallel training under torchrun."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from typer.testing import CliRunner

from dmptools.cli import app
from dmptools.digits import DigitSettings, generate_digits

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "tiny.npz"
    generate_digits(DigitSettings(n_per_digit=12, seed=4)).save(path)
    return path


def test_train_resume_and_errors(tiny, tmp_path):
    runner = CliRunner()
    out = tmp_path / "run"
    args = ["train", "--data", str(tiny), "--model", "cimednet-plus", "--epochs", "2", "--out", str(out),
            "--threads", "1"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "2 epochs (max epochs)" in r.output and "px" in r.output
    assert json.loads((out / "config.json").read_text())["options"]["model"] == "cimednet-plus"
    r = runner.invoke(app, args)
    assert r.exit_code == 1 and "already holds a run" in r.output
    r = runner.invoke(app, ["train", "--resume", "--out", str(out)])
    assert r.exit_code == 0 and "nothing to resume" in r.output
    r = runner.invoke(app, ["train", "--data", str(tiny), "--model", "cimednet", "--loss", "path", "--out",
                            str(tmp_path / "x")])
    assert r.exit_code == 2 and "does not go with the dmp head" in r.output
    r = runner.invoke(app, ["train", "--data", str(tmp_path / "none.npz"), "--model", "cimednet", "--out",
                            str(tmp_path / "y")])
    assert r.exit_code == 1 and "no dataset file" in r.output
    assert not (tmp_path / "x").exists() and not (tmp_path / "y" / "config.json").exists()


def test_python_m_dmptools():
    r = subprocess.run([sys.executable, "-m", "dmptools", "--help"], capture_output=True, text=True, check=True)
    assert "train" in r.stdout and "gen-data" in r.stdout


def test_torchrun_two_processes_end_with_the_same_weights(tiny, tmp_path):
    """The README's torchrun command, on 2 CPU processes (gloo): one run, written by rank 0."""
    line = next(line for line in README.read_text().splitlines() if line.startswith("torchrun "))
    assert re.match(r"torchrun --standalone --nproc_per_node=2 -m dmptools train ", line)
    torchrun = shutil.which("torchrun") or str(Path(sys.executable).parent / "torchrun")
    out = tmp_path / "ddp"
    cmd = [torchrun, "--standalone", "--nproc_per_node=2", "-m", "dmptools", "train", "--data", str(tiny),
           "--model", "cimednet", "--epochs", "3", "--pretrain-epochs", "1", "--batch-size", "16", "--out", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, "\n".join(line for line in r.stderr.splitlines() if not line.startswith("W"))[:4000]
    summary = json.loads((out / "summary.json").read_text())
    digests = summary["last_weights_digest_by_rank"]
    assert summary["world_size"] == 2 and len(digests) == 2 and digests[0] == digests[1]
    assert json.loads((out / "config.json").read_text())["world_size"] == 2
    assert r.stdout.count("3 epochs (max epochs)") == 1  # only rank 0 reports
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "best.pt", "config.json", "excluded.json", "last.pt", "loss.png", "metrics.csv", "summary.json"]
    from dmptools.training import load_run
    from dmptools.training.loop import weights_digest

    last = load_run(out, which="last")
    assert weights_digest(last.model) == digests[0]
    assert torch.isfinite(torch.as_tensor(last.predict(torch.zeros(2, 40, 40).numpy()))).all()


def test_one_training_per_run_directory_and_a_dead_writers_lock_is_taken_over(tiny, tmp_path):
    """While a process holds a run directory, a second `train` into it is refused with a clear
    message and writes nothing; once the holder is killed (SIGKILL: no cleanup), the kernel frees
    the lock and training proceeds."""
    import signal

    out = tmp_path / "run"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom dmptools.fileio import folder_lock\n"
                               f"with folder_lock({str(out)!r}, 'training'):\n"
                               "    print('locked', flush=True)\n    time.sleep(600)\n"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        args = ["train", "--data", str(tiny), "--model", "cimednet", "--epochs", "1", "--out", str(out),
                "--threads", "1"]
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 1 and "another training is writing to" in r.output, r.output
        assert sorted(p.name for p in out.iterdir()) == [".lock"]
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    assert (out / "best.pt").is_file()


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """A dataset and the run a killed run must end up as: (options, its folder)."""
    root = tmp_path_factory.mktemp("whole")
    data = root / "d.npz"
    generate_digits(DigitSettings(n_per_digit=12, seed=4)).save(data)
    common = ["--data", str(data), "--model", "cimednet", "--epochs", "20", "--pretrain-epochs", "2",
              "--threads", "1"]
    whole = subprocess.run([sys.executable, "-m", "dmptools", "train", *common, "--out", str(root / "run")],
                           capture_output=True, text=True)
    assert whole.returncode == 0, whole.stderr
    return common, root / "run"


@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_train_killed_resumes_to_the_same_weights(uninterrupted, tmp_path, sig):
    """`dmptools train` killed (SIGKILL: no cleanup; SIGTERM: a clean exit, 128 + 15) after its
    first epochs, then --resume: the same weights as a run never interrupted, and no temporary
    file left behind."""
    import signal
    import time

    common, whole = uninterrupted
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "dmptools", "train", *common, "--out", str(killed)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    metrics = killed / "metrics.csv"
    while proc.poll() is None and not (metrics.is_file() and len(metrics.read_text().splitlines()) >= 3):
        time.sleep(0.02)
    proc.send_signal(getattr(signal, sig))
    code = proc.wait()
    done = len(metrics.read_text().splitlines()) - 1
    assert done < 20, "the run ended before it could be killed"
    assert code == (-signal.SIGKILL if sig == "SIGKILL" else 128 + signal.SIGTERM)
    r = CliRunner().invoke(app, ["train", "--resume", "--out", str(killed)])
    assert r.exit_code == 0, r.output
    for name in ("best.pt", "last.pt"):
        a = torch.load(whole / name, weights_only=True)["state_dict"]
        b = torch.load(killed / name, weights_only=True)["state_dict"]
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name
    assert not [p.name for p in killed.iterdir() if p.name.endswith(".tmp")]
