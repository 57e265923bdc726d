"""`dmptools gen-data throwing`: executable throws of a target grid as DMPs, in a validated file."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from dmptools.cli import app
from dmptools.digits.dataset import DatasetError
from dmptools.throwing import Arm, height_at
from dmptools.throwing.dataset import generate_dataset, load_dataset
from dmptools.throwing.optimal_release import (ALPHA_RANGE, _evaluate, continue_release, neighbour_changes,
                                               solve_release)
from dmptools.throwing.throws import generate_throws, target_grid


@pytest.fixture(scope="module")
def data():
    return generate_dataset(per_metre=6, seed=1)


def test_grid_of_3_4_1():
    g = target_grid()
    assert g.shape == (144 * 96, 2)
    assert np.allclose(g.min(0), [1.5, 0.0]) and np.allclose(g.max(0), [4.5, 2.0])


def test_throws_are_executable_and_hit_their_targets(data):
    arm = data.arm
    assert len(data) > 0.5 * data.manifest["targets_asked"]
    for j in range(0, len(data), 7):
        y = data.trajectories[j]
        assert arm.within_limits(y).all() and arm.above_floor(y).all()
        assert np.allclose(y[0], y[1], atol=1e-3)  # starts at rest
        assert np.sum(y[0]) == pytest.approx(arm.holder_up, abs=1e-4)  # the holder starts level (3.26)
        p_r = arm.fk(data.q_release[j])
        v_r = arm.jacobian(data.q_release[j]) @ data.qd_release[j]
        assert height_at(p_r, v_r, data.targets[j, 0]) == pytest.approx(data.targets[j, 1], abs=1e-6)
    assert np.all(data.t_end == pytest.approx(2 * data.t_release))
    assert np.all(data.t_end >= 0.3 - 1e-9)


def test_dmp_encoding(data):
    spec = data.spec
    assert spec.n_params == 67 and data.dmp_params.shape == (len(data), 67)
    assert data.dmp_error.max() < 1e-3  # rad, at THROW_DT; docs/throwing.md has the measured figures
    j = 3
    y = spec.rollout(data.dmp_params[j], len(data.trajectories[j]))
    assert np.linalg.norm(y - data.trajectories[j], axis=1).max() == pytest.approx(data.dmp_error[j], rel=1e-3)
    assert set(np.unique(data.split)) == {0, 1, 2}


def test_file_round_trip_and_bad_files(data, tmp_path):
    path = data.save(tmp_path / "t.npz")
    back = load_dataset(path)
    for name in data.ARRAYS:
        assert np.array_equal(getattr(back, name), getattr(data, name)), name
    assert back.manifest == data.manifest and back.arm == data.arm
    assert path.read_bytes() == data.save(tmp_path / "again.npz").read_bytes()  # same content, same bytes
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(DatasetError, match="junk.npz is not a throwing dataset .dmptools-throwing.: it is not an .npz"):
        load_dataset(tmp_path / "junk.npz")
    from dmptools.digits import DigitSettings, generate_digits

    generate_digits(DigitSettings(n_per_digit=2)).save(tmp_path / "digits.npz")
    with pytest.raises(DatasetError, match="dmptools-digits"):
        load_dataset(tmp_path / "digits.npz")
    with pytest.raises(FileNotFoundError):
        load_dataset(tmp_path / "none.npz")
    bad = generate_dataset(per_metre=2)
    bad.dmp_params = bad.dmp_params[:, :66]
    with pytest.raises(DatasetError, match="dmp_params"):
        bad.save(tmp_path / "bad.npz")


def test_continued_releases_follow_one_branch_and_are_minima():
    """A patch of the 3.4.1 grid where the best minimum of (3.24) jumps between branches (by
    2 rad between targets 2 cm apart): the continued releases change smoothly, hit every
    target, cost no more than the best minima found from 864 starts, and are local minima."""
    arm, shape = Arm(), (8, 12)
    targets = target_grid().reshape(96, 144, 2)[40:48, 36:48].reshape(-1, 2)
    best, cont = solve_release(arm, targets), continue_release(arm, targets, shape)
    xb, xc = np.column_stack([best.q, best.alpha]), np.column_stack([cont.q, cont.alpha])
    assert neighbour_changes(xb, shape).max() > 1.0
    assert cont.found.all() and neighbour_changes(xc, shape).max() < 0.02
    assert np.all(cont.cost <= best.cost * (1 + 1e-9))
    lo, hi = np.array([*arm.q_min, ALPHA_RANGE[0]]), np.array([*arm.q_max, ALPHA_RANGE[1]])
    rng = np.random.default_rng(0)
    for _ in range(10):
        y = np.clip(xc + rng.normal(0, 1e-3, xc.shape), lo, hi)
        assert np.all(_evaluate(arm, y[:, :3], y[:, 3], targets)[0] >= cont.cost * (1 - 1e-9))
    with pytest.raises(ValueError, match="the 8 x 12 grid"):
        continue_release(arm, targets[:-1], shape)


def test_the_dataset_reports_its_smoothness(data):
    s = data.manifest["smoothness"]
    assert data.manifest["release"] == "continued"
    assert s["pairs"] > len(data) and 0 < s["median_change_rad"] < s["largest_jump_rad"]
    grid = target_grid(per_metre=6)  # recomputed plainly: the release of each throw by its place in the grid
    where = {tuple(t): np.flatnonzero((grid == t).all(1))[0] for t in data.targets}
    x = {where[tuple(t)]: np.r_[q, a] for t, q, a in zip(data.targets, data.q_release, data.alpha)}
    cols = 18  # 3 m x 6 per metre
    right, above = [(i, i + 1) for i in x if (i + 1) % cols], [(i, i + cols) for i in x]
    changes = [np.abs(x[i] - x[j]).max() for i, j in right + above if j in x]
    assert s["pairs"] == len(changes) and s["largest_jump_rad"] == pytest.approx(max(changes))
    assert s["median_change_rad"] == pytest.approx(np.median(changes))
    with pytest.raises(ValueError, match="release must be one of continued, best"):
        generate_dataset(per_metre=2, release="nearest")


def test_no_executable_throw_is_an_error():
    weak = Arm(links=(0.1, 0.1, 0.05))
    with pytest.raises(ValueError, match="no target"):
        generate_dataset(weak, per_metre=2)
    th = generate_throws(Arm(), np.array([[-3.0, 0.0]]))  # behind the robot
    assert len(th.targets) == 0 and th.reasons["no release"] == 1


def test_cli(tmp_path):
    res = CliRunner().invoke(app, ["gen-data", "throwing", "--per-metre", "3", "--out", str(tmp_path / "t.npz"),
                                   "--preview", str(tmp_path / "t.png")])
    assert res.exit_code == 0, res.output
    assert "executable throws" in res.output and (tmp_path / "t.png").stat().st_size > 0
    assert "largest change between neighbouring throws" in res.output
    assert len(load_dataset(tmp_path / "t.npz")) > 0


@pytest.mark.parametrize("arm, message", [
    ("strong", "the arm must be a JSON object"),
    ({"colour": "red"}, "unknown fields colour"),
    ({"links": [0.45, float("nan"), 0.15]}, "links must be three finite numbers"),
    ({"shoulder_height": "high"}, "shoulder_height must be a finite number"),
    ({"qd_max": [1.0, 2.0]}, "qd_max must be three finite numbers"),
])
def test_a_manifest_with_a_bad_arm_does_not_load(data, tmp_path, arm, message):
    """The arm a throwing dataset records is checked when it loads (not when a simulator is built
    from it, deep inside a worker)."""
    import json

    from dmptools.fileio import write_npz_atomic

    path = data.save(tmp_path / "t.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    manifest = json.loads(arrays["manifest"].tobytes())
    manifest["arm"] = arm if isinstance(arm, str) else {**manifest["arm"], **arm}
    arrays["manifest"] = np.frombuffer(json.dumps(manifest).encode(), np.uint8)
    write_npz_atomic(tmp_path / "bad.npz", arrays)
    with pytest.raises(DatasetError, match=message):
        load_dataset(tmp_path / "bad.npz")


@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_gen_data_throwing_killed_keeps_the_old_file_and_a_rerun_gives_the_same_dataset(tmp_path, sig):
    """`gen-data throwing` killed while it works: the file that was there is kept, SIGTERM leaves no
    temporary (after SIGKILL the next write removes it), and the rerun writes the same bytes as a
    run never interrupted."""
    import hashlib
    import signal
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "dmptools", "gen-data", "throwing", "--per-metre", "12"]
    whole = subprocess.run([*cmd, "--out", str(tmp_path / "whole.npz")], capture_output=True, text=True)
    assert whole.returncode == 0, whole.stderr
    out = tmp_path / "t.npz"
    out.write_bytes(b"an older dataset")
    proc = subprocess.Popen([*cmd, "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert proc.stderr.readline().startswith("throwing")  # the work has started
    proc.send_signal(getattr(signal, sig))
    code = proc.wait()
    if code == 0:
        pytest.skip("the dataset was written before the signal arrived")
    assert code == (-signal.SIGKILL if sig == "SIGKILL" else 128 + signal.SIGTERM)
    assert out.read_bytes() == b"an older dataset"
    if sig == "SIGTERM":
        assert not list(tmp_path.glob("*.tmp"))
    again = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert not list(tmp_path.glob("*.tmp"))
    digest = [hashlib.sha256(p.read_bytes()).hexdigest() for p in (out, tmp_path / "whole.npz")]
    assert digest[0] == digest[1]


def test_fig_3_10_targets_can_be_thrown_at():
    """The arm can throw at each of RL's targets within its limits; not at the (3.5, 1.5) m of an
    earlier version, 18.7 cm from every executable throw of the dataset."""
    from dmptools.experiments.configs import RL

    targets = RL().targets
    assert np.array_equal(generate_throws(Arm(), targets).targets, targets)
    assert len(generate_throws(Arm(), [(3.5, 1.5)]).targets) == 0
