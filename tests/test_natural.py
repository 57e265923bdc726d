"""The ``natural`` digit family: every form is drawn, trajectories lie on the ink, human timing,
MNIST's normalisation, determinism, and the s-MNIST family untouched."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from dmptools.digits import DigitSettings, generate_digits
from dmptools.digits import natural as N
from dmptools.digits.generate import _sample
from dmptools.digits.strokes import pieces_to_path


@pytest.fixture(scope="module")
def data():
    return generate_digits(DigitSettings(style="natural", n_per_digit=30, seed=3))


def centre_of_mass_shift(image):
    """(dx, dy) that would move the image's intensity centre of mass to the image centre."""
    w = np.clip(image, 0, None).astype(np.float64)
    ys, xs = np.indices(w.shape)
    c = (np.asarray(w.shape[::-1]) - 1) / 2
    return c - np.array([(xs * w).sum(), (ys * w).sum()]) / w.sum()


def along(img, traj):
    return cv2.remap(img, traj[:, 0].astype(np.float32)[None], traj[:, 1].astype(np.float32)[None], cv2.INTER_LINEAR)[0]


@pytest.mark.parametrize("digit", range(10))
def test_every_form_is_drawn_and_is_one_continuous_stroke(digit):
    rng = np.random.default_rng(digit)
    chosen = {N.choose_form(digit, rng) for _ in range(300)}
    assert chosen == set(N.FORMS[digit])  # every alternative form occurs
    for form in N.FORMS[digit]:
        path = pieces_to_path(N.natural_pieces(digit, form, np.random.default_rng(7)))
        step = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert np.all(np.isfinite(path)) and step.max() < 0.01  # continuous: no jump between pieces
        assert 0.5 < np.ptp(path[:, 1]) < 1.6  # about a digit's height
    forms = [N.natural_path(digit, np.random.default_rng([1, i]))[1] for i in range(200)]
    assert set(forms) == set(N.FORMS[digit])


def test_alternative_forms_differ_where_they_should():
    u = np.random.default_rng
    one = {f: pieces_to_path(N.natural_pieces(1, f, u(0))) for f in N.FORMS[1]}
    assert np.ptp(one["stem"][:, 0]) < 0.15 < np.ptp(one["flag-base"][:, 0])  # the base widens the 1
    four = {f: pieces_to_path(N.natural_pieces(4, f, u(0))) for f in N.FORMS[4]}
    assert np.linalg.norm(four["closed"][0] - four["closed"][-1]) > 0.8  # starts at the top, ends at the foot
    nine = {f: pieces_to_path(N.natural_pieces(9, f, u(0))) for f in ("cusp", "smooth")}
    turn = {f: np.sign(np.diff(np.unwrap(np.arctan2(*np.diff(p[:40], axis=0).T[::-1])))[:20].sum())
            for f, p in nine.items()}
    assert turn["cusp"] == -turn["smooth"] != 0  # the loops turn opposite ways


def test_trajectories_lie_on_the_ink(data):
    ink = np.array([along(data.images[j], data.trajectories[j]).mean() for j in range(len(data))])
    assert ink.min() > 0.6 and np.median(ink) > 0.85


def test_images_are_normalised_like_mnist(data):
    box = []
    for img in data.images:
        ys, xs = np.nonzero(img > 0.5)
        box.append(max(np.ptp(xs), np.ptp(ys)) + 1)
    assert abs(np.median(box) - 20 / 28 * 40) < 1.5  # the digit's box fills 20 / 28 of the image
    # centred by centre of mass, give or take a random shift of up to PEN["shift"] px (of 28) per axis
    shift = np.array([centre_of_mass_shift(img) for img in data.images])
    reach = N.PEN["shift"] * 40 / 28
    assert np.abs(shift).max() < reach + 1.5 and np.abs(shift).mean() > reach / 4
    border = np.concatenate([data.images[:, [0, -1]].reshape(len(data), -1),
                             data.images[:, :, [0, -1]].reshape(len(data), -1)], 1)
    assert border.max() < 0.15  # shifted, but never cut off by the image's edge
    centred = generate_digits(DigitSettings(style="natural", n_per_digit=5, seed=3, natural={"pen": {"shift": 0.0}}))
    shift = np.array([np.linalg.norm(centre_of_mass_shift(img)) for img in centred.images])
    assert np.median(shift) < 0.8 and shift.max() < 2.5


def test_the_pen_starts_and_ends_at_rest_and_slows_in_curves(data):
    for traj in data.trajectories[:50]:
        v = np.linalg.norm(np.diff(traj, axis=0), axis=1) / data.dt
        assert v[0] < 0.01 * v.max() and v[-1] < 0.01 * v.max()
    # the two-thirds power law: along a line, a 4 px arc and a line, the pen's pseudo-time runs
    # (kappa + floor)^(1/3) faster per px on the arc: ((1/4 + 0.05) / 0.05)^(1/3) = 1.82
    path = pieces_to_path([("line", (1.0, 0.0)), ("arc", 0.1, 0.1, -90.0, 180.0), ("line", (-1.0, 0.0))]) * 40
    s, tau, path = N.power_law_arc(path)
    rate = np.diff(tau) / np.diff(s)
    mid = (path[1:] + path[:-1]) / 2
    on_line, on_arc = rate[(mid[:, 0] > 5) & (mid[:, 0] < 35)], rate[mid[:, 0] > 41]
    assert np.median(on_arc) / np.median(on_line) == pytest.approx(6 ** (1 / 3), rel=0.1)


def test_dmp_fits_stay_within_about_a_pixel(data):
    assert np.median(data.dmp_error) < 0.4 and data.dmp_error.max() < 1.5


def test_same_seed_same_file_and_s_mnist_stays_the_default(tmp_path, data):
    again = generate_digits(DigitSettings(style="natural", n_per_digit=30, seed=3))
    a, b = data.save(tmp_path / "a.npz"), again.save(tmp_path / "b.npz")
    assert a.read_bytes() == b.read_bytes()
    assert DigitSettings().style == "s-mnist"  # the dissertation's family stays the default
    with pytest.raises(ValueError, match="unknown style"):
        DigitSettings(style="cursive")


@pytest.mark.parametrize("variant", ["awgn-9.5", "mb", "gray", "vts"])
def test_every_variant_applies_to_the_natural_family(variant):
    clean = _sample(DigitSettings(style="natural"), 6, 11)
    other = _sample(DigitSettings.for_variant(variant, style="natural"), 6, 11)
    if variant == "vts":
        assert np.allclose(other[0], clean[0]) and not np.allclose(other[1], clean[1])
    else:
        assert not np.allclose(other[0], clean[0]) and np.allclose(other[1], clean[1])


def test_one_way_draws_one_writing_direction_per_look_and_leaves_the_rest():
    """The 8s all start at the right and the 9s all turn counter-clockwise; every other sample is
    the very sample of the default family (the same generators per sample)."""
    for seed in range(40):
        assert N.natural_path(8, np.random.default_rng(seed), one_way=True)[1] == "from-right"
        assert N.natural_path(9, np.random.default_rng(seed), one_way=True)[1] != "smooth"
    kw = dict(style="natural", n_per_digit=12, seed=5)
    a, b = generate_digits(DigitSettings(**kw)), generate_digits(DigitSettings(one_way=True, **kw))
    same = ~np.isin(a.labels, (8, 9))
    assert np.array_equal(a.images[same], b.images[same])
    assert not np.array_equal(a.images[~same], b.images[~same])
    assert b.manifest["settings"]["one_way"] is True
    with pytest.raises(ValueError, match="needs style='natural'"):
        DigitSettings(one_way=True)


def test_natural_overrides_change_only_what_they_name_and_are_checked():
    """``DigitSettings.natural`` replaces entries of the family's tables for tuning (the scripts'
    --override): recorded in the manifest, absent from the manifests of the tables as they are,
    and an entry the tables lack is an error before any work."""
    kw = dict(style="natural", n_per_digit=6, seed=2)
    plain, same = generate_digits(DigitSettings(**kw)), generate_digits(DigitSettings(natural={}, **kw))
    assert np.array_equal(plain.images, same.images) and "natural" not in plain.manifest["settings"]
    forms = generate_digits(DigitSettings(natural={"forms": {"1": {"stem": 1.0}}}, **kw))
    ones = plain.labels == 1
    assert not np.array_equal(plain.images[ones], forms.images[ones])
    assert forms.manifest["settings"]["natural"] == {"forms": {"1": {"stem": 1.0}}}
    assert N.FORMS[1]["flag"] == 0.4  # the module's tables untouched
    for bad, match in (({"ink": {}}, "take 'forms', 'pen' and 'traits'"), ({"traits": {"lean": 1}}, "no entry 'lean'"),
                       ({"forms": {"3": {"square": 1.0}}}, "forms of digit 3")):
        with pytest.raises(ValueError, match=match):
            DigitSettings(natural=bad, **kw)
    with pytest.raises(ValueError, match="need style='natural'"):
        DigitSettings(natural={"pen": {"shift": 0.0}})


def test_the_affine_share_moves_that_share_of_digits_by_an_affine_map_and_nothing_else():
    """``PEN["affine"]``: that share of the digits gets 2.5.1.1's affine map after MNIST's framing
    (as ``gen-data amnist`` moves its copies of the real digits), drawn from a generator of its
    own, so the other digits and every shape stay the very samples of the family without it."""
    kw = dict(style="natural", n_per_digit=10, seed=4)
    plain = generate_digits(DigitSettings(**kw))
    half = generate_digits(DigitSettings(natural={"pen": {"affine": 0.5}}, **kw))
    moved = np.array([not np.array_equal(a, b) for a, b in zip(plain.trajectories, half.trajectories)])
    assert 0.3 < moved.mean() < 0.7
    for j in range(len(plain)):
        assert np.array_equal(plain.images[j], half.images[j]) != moved[j]
        if moved[j]:  # the same path under one affine map, with the ink on it; the pen's timing is
            # laid along the moved path, so the samples slide along it: fit the map to nearest points
            a, b = plain.trajectories[j].astype(np.float64), half.trajectories[j].astype(np.float64)
            x = np.hstack([a, np.ones((len(a), 1))])
            M, *_ = np.linalg.lstsq(x, b, rcond=None)
            for _ in range(3):
                M, *_ = np.linalg.lstsq(x[np.linalg.norm(b[:, None] - (x @ M)[None], axis=2).argmin(1)], b, rcond=None)
            gap = np.linalg.norm(b[:, None] - (x @ M)[None], axis=2).min(1)
            assert gap.max() < 0.4 and gap.mean() < 0.1  # px; samples are up to about 0.5 px apart
            assert np.abs(M[:2] - np.eye(2)).max() > 1e-3 or np.abs(M[2]).max() > 1e-3
            assert along(half.images[j], half.trajectories[j]).mean() > 0.6
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="share of the digits"):
            DigitSettings(natural={"pen": {"affine": bad}}, **kw)
