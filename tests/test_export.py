"""From a trained network to a robot: the sheet frame, the robot's rate and limits, the ROS 2 bag,
ONNX export, and the packaging of a run as the package ships a model."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from scipy.interpolate import CubicSpline
import torch
from typer.testing import CliRunner

from dmptools import DMP
from dmptools.cli import app
from dmptools.digits import DigitSettings, generate_digits
from dmptools.export.rosbag import BagError, read_bag, write_bag
from dmptools.export.sheet import LimitError, Limits, Sheet, _peaks, parse_paper, robot_trajectory
from dmptools.training import TrainConfig, load_run, train
from dmptools.training.pretrained import MAX_BYTES, package_run


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A fixed-size and a variable-size network, one epoch on 20 digits per class."""
    root = tmp_path_factory.mktemp("export")
    data = root / "digits.npz"
    generate_digits(DigitSettings(n_per_digit=20, seed=4)).save(data)
    out = {}
    for model in ("cimednet", "cimednet-plus"):
        train(TrainConfig(data=str(data), model=model, epochs=1, threads=1), root / model)
        out[model] = root / model
    return out


def _movement():
    """A 2 s figure of eight on a 40 px page, at rest at t = 0, sampled at 100 Hz."""
    t = np.arange(201) * 0.01
    u = 10 * (t / 2) ** 3 - 15 * (t / 2) ** 4 + 6 * (t / 2) ** 5  # at rest at both ends
    return t, np.column_stack([20 + 12 * np.sin(2 * np.pi * u), 20 + 8 * np.sin(4 * np.pi * u)])


@pytest.mark.parametrize("text, w, h", [("0.1x0.1", 0.1, 0.1), ("210x297mm", 0.21, 0.297),
                                        ("21 x 29.7 cm", 0.21, 0.297), ("0.2X0.1m", 0.2, 0.1)])
def test_paper_sizes_parse_to_metres(text, w, h):
    s = parse_paper(text)
    assert s.width == pytest.approx(w) and s.height == pytest.approx(h)


@pytest.mark.parametrize("text", ["0.1", "0x0.1", "-1x1", "nanx1", "0.1x0.1in", "210x297", "axb", ""])
def test_bad_paper_sizes_are_refused_with_the_format(text):
    with pytest.raises(LimitError, match="WIDTHxHEIGHT|metres"):
        parse_paper(text)


def test_the_page_lands_on_the_sheet_with_y_up_and_the_aspect_kept():
    t = np.arange(3) * 0.01
    y = np.array([[0.0, 0.0], [40.0, 40.0], [20.0, 10.0]])  # top-left, bottom-right corner, a point
    r = robot_trajectory(t, y, (40, 40), Sheet(0.2, 0.1))
    # a square page on a 0.2 x 0.1 m sheet: 0.1 m square in the middle, 2.5 mm per px
    assert r.metres_per_px == pytest.approx(0.0025) and r.unit == "m"
    assert np.allclose(r.position[0], [0.05, 0.1]) and np.allclose(r.position[1], [0.15, 0.0])
    assert np.allclose(r.position[2], [0.1, 0.075])


def test_resampling_keeps_the_movement_and_derivatives_follow_it():
    t, y = _movement()
    own = robot_trajectory(t, y, (40, 40))
    assert own.rate_hz == pytest.approx(100) and np.allclose(own.position, y, atol=1e-12) and own.unit == "px"
    fast = robot_trajectory(t, y, (40, 40), Sheet(0.1, 0.1), rate=500)
    assert fast.rate_hz == 500 and len(fast.t) == 1001 and fast.t[-1] == pytest.approx(2.0)
    assert np.allclose(np.diff(fast.t), 0.002)
    assert np.allclose(fast.position[::5], own.position * [0.0025, -0.0025] + [0, 0.1], atol=1e-12)
    # velocity and acceleration are those of the positions written: central differences agree
    dt = 0.002
    v = (fast.position[2:] - fast.position[:-2]) / (2 * dt)
    a = (fast.position[2:] - 2 * fast.position[1:-1] + fast.position[:-2]) / dt**2
    assert np.abs(v - fast.velocity[1:-1]).max() < 1e-3 * np.abs(fast.velocity).max()
    assert np.abs(a - fast.acceleration[1:-1]).max() < 2e-2 * np.abs(fast.acceleration).max()
    assert np.allclose(fast.velocity[0], 0)  # a DMP starts at rest


def test_a_movement_too_fast_is_slowed_to_the_limits_or_refused():
    t, y = _movement()
    sheet = Sheet(0.1, 0.1)
    free = robot_trajectory(t, y, (40, 40), sheet, rate=500)
    vmax, amax = free.peak_speed / 2, free.peak_accel / 9
    slowed = robot_trajectory(t, y, (40, 40), sheet, rate=500, limits=Limits(vmax, amax))
    assert slowed.peak_speed <= vmax and slowed.peak_accel <= amax
    assert slowed.time_scale == pytest.approx(3.0, rel=1e-3)  # the acceleration decides: sqrt(9)
    assert slowed.t[-1] == pytest.approx(6.0, abs=0.003) and np.allclose(slowed.position[-1], free.position[-1])
    speed_only = robot_trajectory(t, y, (40, 40), sheet, rate=500, limits=Limits(max_speed=vmax))
    assert speed_only.time_scale == pytest.approx(2.0, rel=1e-3)
    ok = robot_trajectory(t, y, (40, 40), sheet, rate=500, limits=Limits(2 * free.peak_speed, 2 * free.peak_accel))
    assert ok.time_scale == 1.0 and np.array_equal(ok.position, free.position)
    with pytest.raises(LimitError, match=r"peak speed .*--max-speed .*slowing it by 2\.000x"):
        robot_trajectory(t, y, (40, 40), sheet, limits=Limits(max_speed=vmax, slow=False))
    with pytest.raises(LimitError, match="give the sheet"):
        robot_trajectory(t, y, (40, 40), None, limits=Limits(max_speed=1.0))
    for bad in (0, -1.0, float("nan"), float("inf"), True):
        with pytest.raises(LimitError):
            Limits(max_speed=bad)
        with pytest.raises(LimitError, match="rate"):
            robot_trajectory(t, y, (40, 40), sheet, rate=bad)


def test_a_slowed_movement_meets_the_speed_limit_at_every_rate():
    # the peak speed is found exactly (the roots of d|v|^2/dt per segment), not on a grid: a
    # movement slowed to the limit stays within it however densely it is resampled
    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 40)
    y = 20 + np.cumsum(rng.normal(size=(40, 2)), 0)
    spline = CubicSpline(t, y, bc_type=((1, np.zeros(2)), "not-a-knot"))
    dense = np.linalg.norm(spline(np.linspace(0, 1, 400_001), 1), axis=1).max()
    speed, _ = _peaks(spline)
    assert dense <= speed <= dense * (1 + 1e-6)
    sheet = Sheet(0.1, 0.1)
    vmax = robot_trajectory(t, y, (40, 40), sheet).peak_speed / 3
    for rate in (97.0, 500.0, 1999.0, 10_000.0):
        slowed = robot_trajectory(t, y, (40, 40), sheet, rate=rate, limits=Limits(max_speed=vmax))
        assert slowed.peak_speed <= vmax and slowed.peak_speed > 0.99 * vmax


def test_a_ros2_bag_reads_back_the_same_samples(tmp_path):
    t, y = _movement()
    r = robot_trajectory(t, y, (40, 40), Sheet(0.1, 0.1), rate=500)
    write_bag(tmp_path / "move.mcap", r)
    back = read_bag(tmp_path / "move.mcap")
    assert back["frame_id"] == "sheet" and back["joint_names"] == ["pen"]
    assert np.abs(back["t"] - r.t).max() < 1e-9
    for key, mine in (("position", r.position), ("velocity", r.velocity), ("acceleration", r.acceleration)):
        assert np.array_equal(back[key][:, :2], mine) and not back[key][:, 2].any()
    write_bag(tmp_path / "again.mcap", r)  # the same trajectory gives the same bytes
    assert (tmp_path / "again.mcap").read_bytes() == (tmp_path / "move.mcap").read_bytes()
    with pytest.raises(BagError, match="metres"):
        write_bag(tmp_path / "px.mcap", robot_trajectory(t, y, (40, 40)))
    (tmp_path / "junk.mcap").write_bytes(b"\x89MCAP0\r\nnot really")
    with pytest.raises(BagError, match="not a readable MCAP"):
        read_bag(tmp_path / "junk.mcap")


def test_eval_predict_writes_a_robot_trajectory_on_the_sheet(runs, tmp_path):
    digit = generate_digits(DigitSettings(digits=(3,), n_per_digit=1, seed=8)).images[0]
    img = tmp_path / "three.png"
    cv2.imwrite(str(img), np.clip(255 - 255 * cv2.resize(digit, (120, 120)), 0, 255).astype(np.uint8))
    out = tmp_path / "robot"
    res = CliRunner().invoke(app, ["eval", "predict", str(img), "--run", str(runs["cimednet"]), "--out", str(out),
                                   "--paper", "100x100mm", "--rate", "500", "--max-speed", "0.05", "--mcap"])
    assert res.exit_code == 0, res.output
    rows = np.loadtxt(out / "three.csv", delimiter=",", skiprows=1)
    header = (out / "three.csv").read_text().splitlines()[0]
    assert header == "t,x,y,vx,vy,ax,ay" and rows.shape[1] == 7
    assert np.allclose(np.diff(rows[:, 0]), 0.002) and (0 <= rows[:, 1:3]).all() and (rows[:, 1:3] <= 0.1).all()
    assert np.linalg.norm(rows[:, 3:5], axis=1).max() <= 0.05
    doc = json.loads((out / "three.json").read_text())
    robot = doc["robot"]
    assert robot["unit"] == "m" and robot["rate_hz"] == 500 and robot["paper_m"] == [0.1, 0.1]
    assert robot["metres_per_px"] == pytest.approx(0.1 / 40) and robot["peak_speed_m_per_s"] <= 0.05
    bag = read_bag(out / "three.mcap")
    assert np.allclose(bag["position"][:, :2], rows[:, 1:3], rtol=1e-8, atol=1e-12)
    assert np.allclose(bag["t"], rows[:, 0], atol=1e-9)
    # the movement of the primitive is what was written, only on the sheet
    spec = load_run(runs["cimednet"]).spec
    y = spec.rollout(np.array(doc["params"]), int(round(doc["params"][spec.tau_index] / spec.dt)) + 1)
    k = robot["time_scale"]
    on_sheet = y * [0.0025, -0.0025] + [0, 0.1]
    idx = np.rint(np.arange(len(y)) * 0.01 * k * 500).astype(int)
    keep = idx < len(rows)
    assert np.abs(rows[idx[keep], 1:3] - on_sheet[keep]).max() < 1e-4 * max(1.0, k)
    # limits without a sheet, a bag without a sheet: refused before anything is written
    for i, (args, message) in enumerate(((["--max-speed", "0.1"], "give the sheet"), (["--mcap"], "--paper"),
                                         (["--rate", "0"], "rate"),
                                         (["--paper", "0.1x0.1", "--max-accel", "0.0001", "--on-limit", "error"],
                                          "too fast"))):
        bad = tmp_path / f"bad{i}"
        res = CliRunner().invoke(app, ["eval", "predict", str(img), "--run", str(runs["cimednet"]), "--out",
                                       str(bad), *args])
        assert res.exit_code != 0 and message in res.output and not bad.exists(), res.output


@pytest.mark.parametrize("model", ["cimednet", "cimednet-plus"])
def test_onnx_export_gives_the_parameters_torch_gives(runs, tmp_path, model):
    ort = pytest.importorskip("onnxruntime")
    out = tmp_path / f"{model}.onnx"
    res = CliRunner().invoke(app, ["export", str(runs[model]), "--onnx", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads(out.with_suffix(".json").read_text())
    run = load_run(runs[model])
    assert doc["format"] == "dmptools-onnx" and doc["variable_size"] == (model == "cimednet-plus")
    assert DMP.from_dict(doc["rollout"]["spec"]) == run.spec and doc["rollout"]["layout"]["tau"] == [50, 51]
    session = ort.InferenceSession(out.read_bytes())
    rng = np.random.default_rng(0)
    shapes = [(1, 40, 40), (5, 40, 40)] + ([(2, 64, 96), (1, 17, 200)] if model == "cimednet-plus" else [])
    for shape in shapes:
        x = rng.random(shape, dtype=np.float32)
        got = session.run(["params"], {"images": x})[0]
        with torch.no_grad():
            want = run.model(torch.from_numpy(x)).numpy()
        assert got.shape == want.shape
        assert np.abs(got - want).max() <= 1e-5 * max(1.0, np.abs(want).max()), shape
    bad = CliRunner().invoke(app, ["export", str(runs[model]), "--onnx", str(tmp_path / "x.json")])
    assert bad.exit_code == 1 and "suffix other than .json" in bad.output


def test_a_run_is_packaged_as_the_package_ships_a_model(runs, tmp_path):
    files = package_run(runs["cimednet"], tmp_path / "model")
    assert set(files) == {"config.json", "best.pt"}
    config = json.loads((tmp_path / "model" / "config.json").read_text())
    assert config["options"]["data"] == f"{runs['cimednet'].parent.name}/digits.npz"  # no machine's paths
    assert (tmp_path / "model" / "best.pt").read_bytes() == (runs["cimednet"] / "best.pt").read_bytes()
    run, packaged = load_run(runs["cimednet"]), load_run(tmp_path / "model")
    x = torch.rand(3, 40, 40)
    assert np.array_equal(run.predict(x), packaged.predict(x))
    assert sum((tmp_path / "model" / f).stat().st_size for f in files) <= MAX_BYTES
    assert package_run(runs["cimednet"], tmp_path / "again") == files  # the same bytes again
