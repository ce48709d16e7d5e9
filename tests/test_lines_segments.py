"""The batched line and parabola fits (gpudist.lines.segments) agree with the per-set ones to
rounding, and join_lines' pair pre-test skips only pairs the exact test refuses: its output
is the same with the pre-test as without it."""
import numpy as np
import pytest

from gpudist.lines import join, segments
from gpudist.lines.geometry import fit_line


def _sets(rng, n_sets=12):
    """Point sets (noisy bent lines of random direction, place and length) with normals."""
    out = []
    for _ in range(n_sets):
        m = int(rng.integers(5, 300))
        t = np.sort(rng.uniform(-400, 400, m))
        v = rng.uniform(-5e-4, 5e-4) * t ** 2 + rng.normal(0.0, 0.3, m)
        phi = rng.uniform(0, np.pi)
        d, n = np.array([np.cos(phi), np.sin(phi)]), np.array([-np.sin(phi), np.cos(phi)])
        p = rng.uniform(-300, 300, 2) + t[:, None] * d + v[:, None] * n
        nc = rng.normal(n, 0.02, (m, 2))
        out.append((p, nc / np.hypot(*nc.T)[:, None]))
    return out


def test_batched_lines_match_fit_line():
    rng = np.random.default_rng(11)
    sets = _sets(rng)
    counts = np.array([len(p) for p, _ in sets])
    n, rho = segments.fit_line_segments(np.concatenate([p for p, _ in sets]),
                                        segments.segment_starts(counts), counts)
    for (p, _), ni, ri in zip(sets, n, rho):
        n1, r1, _ = fit_line(p)
        assert np.allclose(ni, n1, rtol=0, atol=1e-12)    # signed alike, not just parallel
        assert abs(ri - r1) <= 1e-9


def test_batched_parabola_residuals_match_the_exact_fit():
    """Residuals within 1e-9 px (measured on photos: 1.4e-12 px) and the normals' sines
    within 1e-12 of join._parabola_fit's, on every well-conditioned set."""
    rng = np.random.default_rng(12)
    sets = _sets(rng)
    counts = np.array([len(p) for p, _ in sets])
    starts = segments.segment_starts(counts)
    across, sin_d, ok = segments.parabola_residuals(np.concatenate([p for p, _ in sets]),
                                                    np.concatenate([c for _, c in sets]),
                                                    starts, counts)
    assert ok.all()
    sin_tol = np.sin(np.deg2rad(3.0))
    for (p, nc), a, m in zip(sets, np.split(across, starts[1:]), np.split(sin_d, starts[1:])):
        exact, along = join._parabola_fit(p, nc, sin_tol)
        assert np.max(np.abs(np.abs(a) - np.abs(exact))) <= 1e-9
        close = np.abs(m - sin_tol) > 1e-12
        assert np.array_equal((m <= sin_tol)[close], along[close])


def test_a_union_without_direction_is_left_to_the_exact_test(monkeypatch):
    """Two crosses of four points at one place: their union's scatter is isotropic, so its
    line's direction is rounding (the per-set fit may take the other axis)."""
    cross = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    c, s = np.cos(0.4), np.sin(0.4)
    p = np.vstack([cross, cross @ np.array([[c, -s], [s, c]]).T]) * 0.3 + [231.0, -149.5]
    nc = np.tile([0.0, 1.0], (8, 1))
    counts = np.array([8])
    _, _, ok = segments.parabola_residuals(p, nc, segments.segment_starts(counts), counts)
    assert not ok[0]
    lines = [(np.arange(4), 4), (np.arange(4, 8), 4)]
    fast = join.join_lines(p, nc, lines, 1.0)
    monkeypatch.setattr(join, "_may_join", lambda *args: {})
    assert [i.tolist() for i, _ in fast] == [i.tolist() for i, _ in join.join_lines(
        p, nc, lines, 1.0)]


def test_degenerate_set_is_flagged_not_trusted():
    """Three points at one place: the normal equations of the parabola are singular."""
    p = np.array([[5.0, 2.0], [5.0, 2.0], [5.0, 2.0]])
    nc = np.tile([1.0, 0.0], (3, 1))
    counts = np.array([3])
    _, _, ok = segments.parabola_residuals(p, nc, segments.segment_starts(counts), counts)
    assert not ok[0]


@pytest.mark.parametrize("seed", [21, 22])
def test_join_lines_is_the_same_without_the_pair_pre_test(monkeypatch, seed):
    """Pieces of bent lines, some continuing each other, one per row parallel 3 px beside
    them (a pair the pre-test skips)."""
    rng = np.random.default_rng(seed)
    parts = []
    for row in range(6):
        curve, off = rng.uniform(-3e-4, 3e-4), 60.0 * row + rng.uniform(0, 3)
        for a, shift in ((-300, 0.0), (-120, 0.0), (60, 0.0), (240, 0.0), (-40, 3.0)):
            t = np.linspace(a, a + rng.uniform(40, 120), int(rng.integers(30, 90)))
            v = off + shift + curve * t ** 2 + rng.normal(0, 0.2, t.size)
            slope = 2 * curve * t
            nrm = np.column_stack([-slope, np.ones_like(t)]) / np.hypot(slope, 1)[:, None]
            parts.append((np.column_stack([t, v]), nrm))
    u = np.concatenate([p for p, _ in parts])
    nc = np.concatenate([n for _, n in parts])
    ends = np.cumsum([0] + [len(p) for p, _ in parts])
    lines = [(np.arange(a, b), 5) for a, b in zip(ends[:-1], ends[1:])]
    exact = join._across_one_parabola
    calls = []
    monkeypatch.setattr(join, "_across_one_parabola",
                        lambda *args: calls.append(1) or exact(*args))
    fast = join.join_lines(u, nc, lines, 1.0)
    n_fast = len(calls)
    monkeypatch.setattr(join, "_may_join", lambda *args: {})     # every pair tested exactly
    slow = join.join_lines(u, nc, lines, 1.0)
    assert 2 <= len(fast) < len(lines)                           # some joined, not all
    assert n_fast < len(calls) - n_fast                          # the pre-test skipped some
    assert [v for _, v in fast] == [v for _, v in slow]
    assert all(np.array_equal(a, b) for (a, _), (b, _) in zip(fast, slow))
