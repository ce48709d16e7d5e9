"""join_lines: pieces of one bent scene line are joined across gaps; pieces of two parallel
lines a few pixels apart, or of opposite polarity, are not."""
import numpy as np
import pytest

from gpudist.lines.join import join_lines


def _bent(t, offset=0.0, curve=2e-4, noise=0.05, rng=None):
    """Points of v = 40 + offset + curve t^2 (a straight line under a model not yet right)
    at positions ``t``, ``noise`` px across, and their normals along the parabola."""
    v = 40.0 + offset + curve * t ** 2
    if rng is not None:
        v = v + rng.normal(0.0, noise, t.size)
    slope = 2.0 * curve * t
    nrm = np.column_stack([-slope, np.ones_like(t)]) / np.hypot(slope, 1.0)[:, None]
    return np.column_stack([t, v]), nrm


def _pieces(*parts):
    """(u, nc, lines) of the pieces ``parts`` (each (points, normals)), one line each."""
    u = np.concatenate([p for p, _ in parts])
    nc = np.concatenate([n for _, n in parts])
    ends = np.cumsum([0] + [len(p) for p, _ in parts])
    return u, nc, [(np.arange(a, b), 10) for a, b in zip(ends[:-1], ends[1:])]


def test_pieces_of_one_bent_line_are_joined_across_gaps():
    rng = np.random.default_rng(3)
    # three pieces of one line (18 px of bend at the ends), 100 px gaps between them
    parts = [_bent(np.linspace(a, a + 100, 101), rng=rng) for a in (-300, -100, 100)]
    u, nc, lines = _pieces(*parts)
    out = join_lines(u, nc, lines, 1.5)
    assert len(out) == 1
    assert out[0][0].size == u.shape[0] and out[0][1] == 30


def test_parallel_pieces_a_few_pixels_apart_are_not_joined():
    """Side by side along one direction but 4 px apart across it (a sticker's edge and the
    plastic's beside it): one curve through both is far rougher than either."""
    rng = np.random.default_rng(4)
    parts = [_bent(np.linspace(-300, -100, 201), rng=rng),
             _bent(np.linspace(-80, 120, 201), offset=4.0, rng=rng)]
    u, nc, lines = _pieces(*parts)
    assert len(join_lines(u, nc, lines, 3.0)) == 2


def test_pieces_of_opposite_polarity_are_not_joined():
    rng = np.random.default_rng(5)
    (pa, na), (pb, nb) = (_bent(np.linspace(a, a + 100, 101), rng=rng) for a in (-300, 0))
    u, nc, lines = _pieces((pa, na), (pb, -nb))
    assert len(join_lines(u, nc, lines, 1.5)) == 2


def test_crossing_lines_are_not_joined():
    rng = np.random.default_rng(6)
    t = np.linspace(0, 200, 201)
    a = _bent(t, curve=0.0, rng=rng)
    rot = np.deg2rad(20.0)
    r = np.array([[np.cos(rot), -np.sin(rot)], [np.sin(rot), np.cos(rot)]])
    b = (a[0] @ r.T + [250.0, 0.0], a[1] @ r.T)
    u, nc, lines = _pieces(a, b)
    assert len(join_lines(u, nc, lines, 1.5)) == 2


def test_detector_join_must_be_a_bool():
    from gpudist.lines import LineDetector
    with pytest.raises(TypeError, match="join: expected a bool"):
        LineDetector(join="yes")
