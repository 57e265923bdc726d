"""DTW and arc-length resampling (2.5.3) against a plain dynamic programme and known cases."""

from __future__ import annotations

import numpy as np
import pytest

from dmptools.evaluation import dtw_distance, dtw_distances, resample_arc_length


def reference_dtw(a: np.ndarray, b: np.ndarray, normalize: str = "lengths", band: int | None = None) -> float:
    """The textbook O(nm) programme, with the number of cells on the optimal path (ties: diagonal)."""
    n, m = len(a), len(b)
    half = max(band, abs(n - m)) if band is not None else max(n, m)
    D = np.full((n + 1, m + 1), np.inf)
    K = np.zeros((n + 1, m + 1), int)
    D[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            if abs(i - j) > half:
                continue
            options = [(D[i - 1, j - 1], K[i - 1, j - 1]), (D[i - 1, j], K[i - 1, j]), (D[i, j - 1], K[i, j - 1])]
            best, k = min(options, key=lambda o: o[0])
            D[i, j] = np.linalg.norm(a[i - 1] - b[j - 1]) + best
            K[i, j] = k + 1
    total = D[n, m]
    return {"none": total, "lengths": total / (n + m), "path": total / K[n, m]}[normalize]


def random_walk(rng, n, d=2):
    return np.cumsum(rng.normal(0, 1, (n, d)), axis=0)


@pytest.mark.parametrize("normalize", ["lengths", "path", "none"])
def test_dtw_matches_the_plain_programme(normalize):
    rng = np.random.default_rng(1)
    pairs = [(random_walk(rng, int(rng.integers(1, 40))), random_walk(rng, int(rng.integers(1, 40))))
             for _ in range(30)]
    got = dtw_distances([a for a, _ in pairs], [b for _, b in pairs], normalize=normalize)
    ref = [reference_dtw(a, b, normalize) for a, b in pairs]
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("band", [0, 1, 3, 10])
def test_sakoe_chiba_band_matches_the_plain_programme(band):
    rng = np.random.default_rng(band)
    for _ in range(15):
        a, b = random_walk(rng, int(rng.integers(2, 30)), 3), random_walk(rng, int(rng.integers(2, 30)), 3)
        for normalize in ("lengths", "path"):
            assert dtw_distance(a, b, normalize, band) == pytest.approx(reference_dtw(a, b, normalize, band), rel=1e-12)
        assert dtw_distance(a, b, band=band) >= dtw_distance(a, b) - 1e-12  # a band only removes alignments


def test_known_cases():
    rng = np.random.default_rng(2)
    a = random_walk(rng, 80)
    assert dtw_distance(a, a) == 0.0 and dtw_distance(a, a, "path") == 0.0
    # shifted by v orthogonal to the curve's plane, every other alignment costs more: exactly |v|
    flat = np.concatenate([a, np.zeros((len(a), 1))], 1)
    v = np.array([0.0, 0.0, 5.0])
    assert dtw_distance(flat, flat + v, "path") == pytest.approx(5.0, rel=1e-12)
    assert dtw_distance(flat, flat + v, "lengths") == pytest.approx(5.0 * len(a) / (2 * len(a)), rel=1e-12)
    # in its own plane the warp may do better than the diagonal, never worse
    assert dtw_distance(a, a + [3.0, -4.0], "path") <= 5.0 + 1e-12
    # the same curve sampled twice as densely is (nearly) the same curve
    t = np.linspace(0, 1, 101)
    curve = lambda u: np.stack([np.cos(3 * u), np.sin(2 * u)], -1) * 10
    coarse = curve(t)
    spacing = np.linalg.norm(np.diff(coarse, axis=0), axis=1).max()
    assert dtw_distance(coarse, curve(np.linspace(0, 1, 201)), "path") < 0.5 * spacing
    # symmetric
    b = random_walk(rng, 60)
    assert dtw_distance(a, b) == pytest.approx(dtw_distance(b, a), rel=1e-12)
    # single points: the distances to every point of the other path
    assert dtw_distance(a[:1], b, "none") == pytest.approx(np.linalg.norm(b - a[0], axis=1).sum(), rel=1e-12)


def test_threads_give_the_same_numbers():
    rng = np.random.default_rng(3)
    a = [random_walk(rng, int(rng.integers(50, 300))) for _ in range(64)]
    b = [random_walk(rng, int(rng.integers(50, 300))) for _ in range(64)]
    one = dtw_distances(a, b, threads=1)
    assert np.array_equal(one, dtw_distances(a, b, threads=2))
    assert np.array_equal(one[5:9], dtw_distances(a[5:9], b[5:9]))
    assert dtw_distances([], []).shape == (0,)


def test_bad_inputs():
    a = np.zeros((5, 2))
    with pytest.raises(ValueError, match="pairs need equal counts"):
        dtw_distances([a, a], [a])
    with pytest.raises(ValueError, match="NaN"):
        dtw_distance(a, np.full((3, 2), np.nan))
    with pytest.raises(ValueError, match="n >= 1"):
        dtw_distance(a, np.zeros((0, 2)))
    with pytest.raises(ValueError, match="same number of coordinates"):
        dtw_distances([a], [np.zeros((4, 3))])
    with pytest.raises(ValueError, match="normalize"):
        dtw_distance(a, a, normalize="mean")
    with pytest.raises(ValueError, match="band"):
        dtw_distance(a, a, band=-2)


def test_resample_keeps_endpoints_and_spacing():
    rng = np.random.default_rng(4)
    path = random_walk(rng, 40) * 3
    path = np.insert(path, 10, path[10], axis=0)  # a repeated point (the pen at rest)
    r = resample_arc_length(path, 0.2)
    assert np.array_equal(r[0], path[0]) and np.allclose(r[-1], path[-1], atol=1e-9)
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert len(r) == round(length / 0.2) + 1
    # equal steps along the original polyline: the chord of each step is at most the step
    step = length / (len(r) - 1)
    chords = np.linalg.norm(np.diff(r, axis=0), axis=1)
    assert abs(step - 0.2) < 0.2 * 0.01 and chords.max() <= step + 1e-9 and np.median(chords) > 0.95 * step
    with pytest.raises(ValueError, match="step"):
        resample_arc_length(path, 0.0)
    assert resample_arc_length(np.zeros((3, 2))).shape == (2, 2)  # a dot: two copies of the point


def test_a_path_that_flies_off_the_page_is_resampled_at_bounded_memory():
    """A prediction 1e12 px long would need 5e12 points at 0.2 px: it gets MAX_POINTS, with the
    endpoints kept, instead of a MemoryError."""
    from dmptools.evaluation.distance import MAX_POINTS, resample_arc_length

    p = resample_arc_length(np.array([[0.0, 0.0], [1e12, 0.0]]))
    assert p.shape == (MAX_POINTS, 2) and p[0, 0] == 0 and p[-1, 0] == 1e12
    assert resample_arc_length(np.array([[0.0, 0.0], [2.0, 0.0]])).shape == (11, 2)  # 0.2 px steps as before
