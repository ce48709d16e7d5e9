"""remap_taps and remap_u8_block (kernels/remap.cl, the linear and cubic resampling of
FrameResampler) on maps written by hand: source points one float32 step below an integer, where
floor and fraction must be exact, and footprints at the frame's first pixel and edges."""
import numpy as np
import pyopencl as cl
import pytest

from gpudist import RadialModel, reference as ref
from gpudist.maps import DistortionMap
from gpudist.resample import FrameResampler

SIZE = (1024, 12)        # wide: float32 steps near x = 1000 are 6e-5 px


def _resampler_on(map_xy, interpolation, device, fill=0):
    """A FrameResampler whose (identity) map is replaced by ``map_xy`` ((h, w, 2) float32)."""
    h, w = map_xy.shape[:2]
    dmap = DistortionMap(RadialModel(((w - 1) / 2, (h - 1) / 2), [1.0]), (w, h), device=device)
    dmap.finish()
    cl.enqueue_copy(dmap.queue, dmap.buffer, np.ascontiguousarray(map_xy, np.float32))
    dmap.finish()
    return FrameResampler(dmap, interpolation, fill)


def _below_integers(rng, size=SIZE):
    """Source points one float32 step below an integer (x + 16 in float32 rounds them up),
    the rest anywhere in [-3, n + 2]."""
    w, h = size
    pts = np.stack([rng.uniform(-3, w + 2, (h, w)), rng.uniform(-3, h + 2, (h, w))],
                   -1).astype(np.float32)
    ints = np.round(pts[::2]).astype(np.float32)
    pts[::2] = np.nextafter(ints, np.float32(-np.inf))
    pts[0, 0] = (0.25, 0.25)                             # the footprint at the first pixel
    pts[0, 1] = (w - 1.0, h - 1.0)                       # the last pixel, exactly
    return pts


@pytest.mark.parametrize("interpolation", ["linear", "cubic"])
@pytest.mark.parametrize("dtype, channels", [(np.uint16, 3), (np.float32, 1), (np.uint8, 4)])
def test_fraction_just_below_an_integer_uses_the_floor_tap(interpolation, dtype, channels,
                                                           rng, device):
    w, h = SIZE
    pts = _below_integers(rng)
    res = _resampler_on(pts, interpolation, device, fill=7)
    img = rng.random((h, w, channels))
    frame = img.astype(np.float32) if dtype == np.float32 else (
        img * np.iinfo(dtype).max).round().astype(dtype)
    frame = frame[..., 0] if channels == 1 else frame
    out = res(frame)
    expect = ref.remap(frame, pts.astype(np.float64), interpolation, 7)
    if dtype == np.float32:
        np.testing.assert_allclose(out, expect, atol=2e-3 if interpolation == "cubic" else 1e-4)
    else:
        # noise of full contrast: a tap off by one float32 step of fraction would be 2 levels
        diff = np.abs(out.astype(np.float64) - ref.to_dtype(expect, dtype))
        assert diff.max() <= 1, f"max difference {diff.max()} levels"


@pytest.mark.parametrize("interpolation", ["linear", "cubic"])
@pytest.mark.parametrize("channels", [1, 3, 4])
def test_packed_taps_match_their_twin(interpolation, channels, rng, device):
    """pack_taps's offsets and fractions equal the float64 twin's (exactly where the fast branch
    reads them): points one float32
    step below an integer, NaN and infinite entries, far outside, and the footprints that end
    at the frame's last element (inside for 1 and 4 channels, not for 3)."""
    w, h = SIZE
    taps = 2 if interpolation == "linear" else 4
    pts = _below_integers(rng)
    pts[1, :4] = [(np.nan, 3.0), (5.0, np.inf), (-np.inf, np.nan), (1e30, -1e30)]
    last = (w - taps + (taps // 2 - 1), h - taps + (taps // 2 - 1))    # bx, by at the far end
    pts[1, 4:7] = [(last[0] + 0.5, last[1] + 0.25), (last[0] + 0.5, last[1] - 0.75),
                   (last[0] - 0.5, last[1] + 0.25)]
    res = _resampler_on(pts, interpolation, device)
    off_buf, frac_buf = res._packed_taps(channels)
    off = np.empty((h, w), np.int32)
    frac = np.empty((h, w, 2), np.float32)
    cl.enqueue_copy(res.queue, off, off_buf)
    cl.enqueue_copy(res.queue, frac, frac_buf)
    expect_off, expect_frac = ref.pack_taps(pts, SIZE, interpolation, channels)
    np.testing.assert_array_equal(off, expect_off)
    inside = expect_off >= 0
    np.testing.assert_array_equal(frac[inside], expect_frac[inside])    # exact: x >= 0 there
    # x in (-1, 0): x + 1 rounds in float32 (the clamped branch computes it the same way)
    np.testing.assert_allclose(frac[~inside], expect_frac[~inside], rtol=0, atol=6e-8)
    assert (off[1, :4] == -1).all() and (off[1, 5:7] >= 0).all()
    assert (off[1, 4] == -1) == (channels == 3)
    assert ((off >= 0).mean() > 0.5) and (off < w * h * channels).all()


@pytest.mark.parametrize("channels", [3, 4])
def test_packed_weights_match_their_twin(channels, rng, device):
    """pack_weights (the map of remap_u8_block): pack_taps's offsets, and weights in 2^-15
    within one unit of the float64 twin's (the kernel's products are float32), summing to 2^15
    (or 2^15 + 1 where w00 would be -1) wherever the offset is used."""
    w, h = SIZE
    pts = _below_integers(rng)
    res = _resampler_on(pts, "linear", device)
    off_buf, wts_buf = res._packed_taps(channels, weights=True)
    off, wts = np.empty((h, w), np.int32), np.empty((h, w, 4), np.uint16)
    cl.enqueue_copy(res.queue, off, off_buf)
    cl.enqueue_copy(res.queue, wts, wts_buf)
    expect_off, expect_wts = ref.pack_weights(pts, SIZE, channels)
    np.testing.assert_array_equal(off, expect_off)
    inside = off >= 0
    diff = np.abs(wts[inside].astype(np.int64) - expect_wts[inside])
    assert diff.max() <= 1 and (diff.max(-1) == 0).mean() > 0.99
    total = wts[inside].astype(np.int64).sum(-1)
    assert ((total == 2**15) | ((total == 2**15 + 1) & (wts[inside][:, 0] == 0))).all()


@pytest.mark.parametrize("channels", [3, 4])
def test_u8_block_is_within_three_hundredths_of_a_level_before_rounding(channels, rng, device):
    """remap_u8_block (8-bit linear, 3 and 4 channels, 4 pixels per work-item; integer blend
    of 15-bit weights) on a width that leaves 3 pixels at each row's end, with footprints
    inside, across the border and outside mixed within blocks: wherever the float64 value lies
    more than 0.03 level from a half level, the output is its rounding, exactly."""
    size = (1023, 12)
    pts = _below_integers(rng, size)
    fill = (7, 200, 31, 90)[:channels]
    res = _resampler_on(pts, "linear", device, fill=fill)
    frame = rng.integers(0, 256, (size[1], size[0], channels), dtype=np.uint8)
    out = res(frame)
    exact = ref.remap(frame, pts.astype(np.float64), "linear", fill)
    far = np.abs(exact - np.floor(exact) - 0.5) > 0.03
    assert far.mean() > 0.9
    np.testing.assert_array_equal(out[far], ref.to_dtype(exact, np.uint8)[far])
    assert np.abs(out.astype(np.int64) - ref.to_dtype(exact, np.uint8)).max() <= 1
    off = ref.pack_taps(pts, size, "linear", channels)[0]
    assert 0.3 < (off >= 0).mean() < 0.95                 # both branches, in the same blocks


@pytest.mark.parametrize("channels", [3, 4])
def test_u8_block_keeps_a_flat_frame_flat(channels, rng, device):
    """Every level k of a flat frame comes back as k wherever the footprint is inside, also
    where pack_weights's four weights sum to 2^15 + 1 (kernels/remap.cl, pack_weights)."""
    size = (1023, 12)
    pts = _below_integers(rng, size)
    # fractions whose three rounded weights overshoot 2^15 (found by a search)
    pts[1, :3] = 1.0 + np.array([[0.999950110912323, 0.9776031374931335],
                                 [0.9974473714828491, 0.9988187551498413],
                                 [0.9782819747924805, 0.9998865127563477]], np.float32)
    res = _resampler_on(pts, "linear", device)
    inside = ref.pack_taps(pts, size, "linear", channels)[0].reshape(size[1], size[0]) >= 0
    wts = ref.pack_weights(pts, size, channels)[1].reshape(-1, 4).astype(np.int64)
    assert (wts.sum(axis=1)[inside.ravel()] == 2**15 + 1).any()        # the case is there
    for level in (0, 1, 127, 128, 254, 255):
        frame = np.full((size[1], size[0], channels), level, dtype=np.uint8)
        assert (res(frame)[inside] == level).all()
