"""Undistorter on PoCL against the numpy float64 reference: maps, resampling (the border and
the fill included), modes, errors, a huge centre, calls from several threads."""
import subprocess
import sys
import threading

import numpy as np
import pytest

from gpudist import RadialModel, Undistorter
from gpudist import reference as ref

SIZE = (320, 240)

# Strong models: a fold inside the image, several real roots, no root beyond the fold,
# a pole of the division model, odd powers.
MAP_MODELS = {
    "barrel": RadialModel((161.5, 118.25), [1.0, 0.0, 4e-6, 0.0, 1e-11]),
    "pincushion_fold": RadialModel((160, 120), [1.0, 0.0, -1.5e-5]),
    "mixed_k2_k4": RadialModel((160, 120), [1.0, 0.0, 3e-6, 0.0, -2e-11]),
    "odd_terms": RadialModel((170, 110), [1.0, -2e-4, 3e-6, -4e-9]),
    "division": RadialModel((150, 110), [1.0, 0.0, 6e-6], kind="division"),
    "division_k4": RadialModel((150, 110), [1.0, 0.0, -8e-6, 0.0, 2e-10], kind="division"),
    "division_pole": RadialModel((160, 120), [1.0, 0.0, -2.5e-5], kind="division"),
}


def _radius_grid(model, size, origin=(0.0, 0.0), step=1.0):
    w, h = size
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    return np.hypot(origin[0] + step * xs - model.center[0], origin[1] + step * ys - model.center[1])


@pytest.mark.parametrize("name", sorted(MAP_MODELS))
def test_map_matches_reference(name, device):
    model = MAP_MODELS[name]
    u = Undistorter(model, SIZE, device=device)
    kmap = u.map
    assert kmap.shape == (SIZE[1], SIZE[0], 2) and kmap.dtype == np.float32
    rmap = ref.radial_map(model, SIZE)
    rh = _radius_grid(model, SIZE)
    # well-conditioned: |g'(rho)| not small at the reference's root
    lam = np.hypot(*(rmap - model.center).transpose(2, 0, 1)) / np.maximum(rh, 1e-300)
    _, dg = model._g_and_dg(np.where(np.isfinite(lam), lam * rh, 1.0))
    # the valid mask is the same except within a pixel of a critical value of g (a fold)
    crit = model.monotone_intervals()[:, 2]
    crit = crit[np.isfinite(crit) & (crit > 0)]
    near_fold = np.zeros(rh.shape, bool)
    for c in crit:
        near_fold |= np.abs(rh - c) < 1.0
    kvalid, rvalid = u.valid, np.isfinite(rmap).all(axis=2)
    assert np.array_equal(kvalid[~near_fold], rvalid[~near_fold])
    well = kvalid & rvalid & (np.abs(dg) > 0.05)
    assert well.mean() > 0.15
    err = np.abs(kmap[well] - rmap[well]).max()
    assert err <= 0.01, f"map differs by {err} px"
    assert np.isnan(kmap[~kvalid]).all()


def test_map_has_invalid_regions_where_no_root(device):
    """Beyond the fold of a pincushion polynomial no positive root exists: NaN, fill."""
    model = MAP_MODELS["pincushion_fold"]
    u = Undistorter(model, SIZE, fill=9, device=device)
    assert 0.05 < (~u.valid).mean() < 0.95
    out = u(np.full((SIZE[1], SIZE[0]), 200, np.uint8))
    assert (out[~u.valid] == 9).all()


FRAME_CASES = [(dt, c) for dt in (np.uint8, np.uint16, np.float32) for c in (1, 3, 4)]


def _frame(rng, dtype, channels):
    shape = (SIZE[1], SIZE[0]) if channels == 1 else (SIZE[1], SIZE[0], channels)
    # smooth + noisy content so that interpolation matters
    ys, xs = np.mgrid[0:SIZE[1], 0:SIZE[0]]
    base = 0.5 + 0.4 * np.sin(xs / 7.0) * np.cos(ys / 5.0)
    img = base[..., None] + 0.1 * rng.standard_normal(shape if channels > 1 else shape + (1,))
    img = np.clip(img, 0, 1).reshape(shape)
    if dtype == np.uint8:
        return (img * 255).round().astype(np.uint8)
    if dtype == np.uint16:
        return (img * 65535).round().astype(np.uint16)
    return img.astype(np.float32)


@pytest.mark.parametrize("interpolation", ["nearest", "linear", "cubic"])
@pytest.mark.parametrize("dtype, channels", FRAME_CASES)
def test_resampling_matches_reference(interpolation, dtype, channels, rng, device):
    model = MAP_MODELS["barrel"]
    u = Undistorter(model, SIZE, interpolation=interpolation, fill=(3, 5, 7, 11)[:max(
        channels, 1)] if channels > 1 else 3, device=device)
    frame = _frame(rng, dtype, channels)
    keep = frame.copy()
    out = u(frame)
    assert np.array_equal(frame, keep), "input modified"
    assert out.dtype == frame.dtype and out.shape == frame.shape
    fill = (3, 5, 7, 11)[:channels] if channels > 1 else 3
    expect = ref.remap(frame, u.map.astype(np.float64), interpolation, fill)
    if dtype == np.float32:
        np.testing.assert_allclose(out, expect, atol=2e-3 if interpolation == "cubic" else 1e-4)
    else:
        diff = np.abs(out.astype(np.float64) - ref.to_dtype(expect, dtype).astype(np.float64))
        # one grey level: rounding of the fixed-point / float32 sums against float64
        assert diff.max() <= 1, f"max difference {diff.max()} grey levels"
        assert (diff > 0).mean() < 0.01


def test_linear_u8_matches_reference_at_1080p_subset(rng, device):
    """The fixed-point 8-bit path on a full-HD frame: within one grey level everywhere."""
    model = RadialModel((960.5, 539.5), [1.0, 0.0, 1.2e-7, 0.0, 3e-14])
    u = Undistorter(model, (1920, 1080), device=device)
    frame = rng.integers(0, 256, (1080, 1920, 3), dtype=np.uint8)
    out = u(frame)
    rows = slice(0, 1080, 37)
    expect = ref.to_dtype(ref.remap(frame, u.map[rows].astype(np.float64), "linear", 0), np.uint8)
    assert np.abs(out[rows].astype(int) - expect).max() <= 1


def test_out_parameter_and_repeat_calls(rng, device):
    u = Undistorter(MAP_MODELS["barrel"], SIZE, device=device)
    frame = _frame(rng, np.uint8, 3)
    out = np.empty_like(frame)
    res = u(frame, out=out)
    assert res is out
    assert np.array_equal(u(frame), out)
    with pytest.raises(ValueError, match="out: expected a writeable C-contiguous"):
        u(frame, out=np.empty((SIZE[1], SIZE[0]), np.uint8))
    with pytest.raises(ValueError, match="not C-contiguous"):
        u(frame, out=np.asfortranarray(np.empty_like(frame)))
    keep = frame.copy()
    with pytest.raises(ValueError, match="sharing its memory"):
        u(frame, out=frame)
    assert np.array_equal(frame, keep)


def test_non_contiguous_input(rng, device):
    u = Undistorter(MAP_MODELS["barrel"], SIZE, device=device)
    frame = _frame(rng, np.uint8, 4)
    view = frame[..., :3]          # non-contiguous (h, w, 3)
    assert np.array_equal(u(view), u(np.ascontiguousarray(view)))


@pytest.mark.parametrize("mode", ["fit", "crop"])
def test_output_modes(mode, device):
    model = RadialModel((160, 120), [1.0, 0.0, 3e-6])   # barrel-like: corners move outwards
    u = Undistorter(model, SIZE, output=mode, device=device)
    m = u.map
    w, h = SIZE
    inside = (m[..., 0] >= -0.5) & (m[..., 0] <= w - 0.5) & (m[..., 1] >= -0.5) & (
        m[..., 1] <= h - 0.5)
    if mode == "crop":
        assert u.valid.all() and inside.all()
        # L > 1 pushes the corners outwards: the inner rectangle of the undistorted frame is
        # larger than the frame, yet smaller than what "fit" shows
        fit = Undistorter(model, SIZE, output="fit", device=device)
        assert 1.0 < u.step < fit.step
        # a slightly larger step (smaller scale) would still be covered; the crop is tight:
        # the output border touches the source border within a few pixels
        assert min(m[..., 0].min() + 0.5, w - 0.5 - m[..., 0].max(), m[..., 1].min() + 0.5,
                   h - 0.5 - m[..., 1].max()) < 3.0
    else:
        assert u.step > 1.0
        # the whole source is visible: its corners' undistorted points lie in the output grid
        corners = model.undistort_points([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5],
                                          [w - 0.5, h - 0.5]])
        p = (corners - u.origin) / u.step
        assert (p >= -0.5 - 1e-6).all() and (p[:, 0] <= w - 0.5 + 1e-6).all() and (
            p[:, 1] <= h - 0.5 + 1e-6).all()
        # and the map matches the reference for the same grid
        rmap = ref.radial_map(model, SIZE, u.origin, u.step)
        ok = u.valid
        assert np.abs(m[ok] - rmap[ok]).max() < 0.01


BAD_FRAMES = [
    (np.zeros((240, 320, 2), np.uint8), ValueError, r"C in 1, 3, 4"),
    (np.zeros((240, 320), np.int32), TypeError, "uint8, uint16 or float32"),
    (np.zeros((240, 321, 3), np.uint8), ValueError, "expected size 320x240"),
    (np.zeros((240,), np.uint8), ValueError, "expected shape"),
    ([[1, 2], [3, 4]], TypeError, "numpy array"),
]


@pytest.mark.parametrize("frame, exc, words", BAD_FRAMES)
def test_bad_frames(frame, exc, words, device):
    u = Undistorter(MAP_MODELS["barrel"], SIZE, device=device)
    with pytest.raises(exc, match=words):
        u(frame)


@pytest.mark.parametrize("kwargs, exc, words", [
    (dict(size=(0, 240)), ValueError, "positive"),
    (dict(size=(-5, 240)), ValueError, "positive"),
    (dict(size=(1, 240)), ValueError, "at least 2x2"),
    (dict(size=(320,)), TypeError, r"expected \(width, height\)"),
    (dict(size=(320.5, 240)), TypeError, "integers"),
    (dict(size=SIZE, interpolation="lanczos"), ValueError, "'nearest', 'linear', 'cubic'"),
    (dict(size=SIZE, output="stretch"), ValueError, "'same', 'fit', 'crop'"),
    (dict(size=SIZE, fill=(1, 2)), ValueError, "fill"),
    (dict(size=SIZE, fill=np.nan), ValueError, "fill"),
])
def test_bad_engine_arguments(kwargs, exc, words, device):
    with pytest.raises(exc, match=words):
        Undistorter(MAP_MODELS["barrel"], device=device, **kwargs)


def test_bad_model_type(device):
    with pytest.raises(TypeError, match="model: expected one of RadialModel"):
        Undistorter({"coeffs": [1]}, SIZE, device=device)


def test_fill_out_of_range_for_dtype(device):
    u = Undistorter(MAP_MODELS["pincushion_fold"], SIZE, fill=300, device=device)
    with pytest.raises(ValueError, match=r"\[0, 255\]"):
        u(np.zeros((240, 320), np.uint8))
    assert u(np.zeros((240, 320), np.uint16)).max() == 300


def test_fill_count_must_match_channels(device):
    u = Undistorter(MAP_MODELS["barrel"], SIZE, fill=(1, 2, 3), device=device)
    with pytest.raises(ValueError, match="expected 1 or 4 values"):
        u(np.zeros((240, 320, 4), np.uint8))
    with pytest.raises(ValueError, match="expected 1 value for 1-channel"):
        u(np.zeros((240, 320), np.uint8))


@pytest.mark.parametrize("fill, exc", [(True, TypeError), ("abc", TypeError),
                                       (np.zeros((2, 2)), TypeError), (1e39, ValueError)])
def test_fill_must_be_numbers_in_float32_range(fill, exc, device):
    with pytest.raises(exc, match="fill"):
        Undistorter(MAP_MODELS["barrel"], SIZE, fill=fill, device=device)


def test_too_large_frames_are_refused(device):
    with pytest.raises(ValueError, match="at most"):
        Undistorter(MAP_MODELS["barrel"], (32000, 17000), device=device)


def test_nearest_rounds_like_the_reference(device):
    """floor(s) + (frac >= 1/2) in float32: 0.49999997 stays on pixel 0."""
    import pyopencl as cl
    u = Undistorter(MAP_MODELS["barrel"], SIZE, interpolation="nearest", device=device)
    frame = np.zeros((SIZE[1], SIZE[0]), np.float32)
    frame[:, 1] = 20.0
    frame[:, 0] = 10.0
    m = np.full((SIZE[1], SIZE[0], 2), 5.0, np.float32)
    m[0, 0] = (np.float32(0.49999997), 5.0)
    m[0, 1] = (np.float32(0.5), 5.0)
    cl.enqueue_copy(u.queue, u.distortion_map.buffer, m)
    out = u(frame)
    expect = ref.remap(frame, m.astype(np.float64), "nearest", 0)
    assert out[0, 0] == expect[0, 0] == 10.0 and out[0, 1] == expect[0, 1] == 20.0


def test_settings_are_fixed_after_construction(device):
    u = Undistorter(MAP_MODELS["barrel"], SIZE, interpolation="cubic", fill=4, device=device)
    assert (u.interpolation, u.output, u.fill) == ("cubic", "same", (4.0,))
    for name in ("interpolation", "output", "fill"):
        with pytest.raises(AttributeError):
            setattr(u, name, "nearest")


@pytest.mark.parametrize("name", ["barrel", "mixed_k2_k4", "division_k4", "division_pole"])
def test_even_and_general_paths_agree(name, device):
    """Even models solve in rh^2 (no square root per pixel); a vanishing odd term sends the
    same lens down the general path: the two maps agree."""
    m = MAP_MODELS[name]
    odd = RadialModel(m.center, np.concatenate([m.coeffs[:1], [1e-300], m.coeffs[2:]]),
                      kind=m.kind)
    a = Undistorter(m, SIZE, device=device).map
    b = Undistorter(odd, SIZE, device=device).map
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = np.isfinite(a)
    assert np.abs(a[ok] - b[ok]).max() < 1e-3


# -- the border: partial taps and the fill ------------------------------------------------------
# test_resampling_matches_reference's barrel model keeps every source 5.8 px or more inside
# the frame, so neither the fill value nor the partial border taps (x in (-1, 0) or (w - 1, w),
# the cubic's 4 x 4 footprint at the edge, pack_map's block cases x0 = -1 and x0 = w - 1) are
# exercised there. This pincushion sends sources across every side of the frame and has no
# source beyond its fold (NaN corners).
BORDER_MODEL = RadialModel((150, 110), [1.0, 0.0, -4e-6])
BORDER_FILL = (3, 5, 7, 11)


def _noise_frame(rng, dtype, channels):
    shape = (SIZE[1], SIZE[0]) if channels == 1 else (SIZE[1], SIZE[0], channels)
    img = rng.random(shape)
    if dtype == np.float32:
        return img.astype(np.float32)
    return (img * np.iinfo(dtype).max).round().astype(dtype)


def test_border_model_sends_sources_across_every_side(device):
    m = Undistorter(BORDER_MODEL, SIZE, device=device).map
    x, y = m[..., 0], m[..., 1]
    w, h = SIZE
    ok = np.isfinite(x)
    assert 0.002 < (~ok).mean() < 0.3                          # invalid corners
    for lo, hi, v in ((-1, 0, x), (w - 1, w, x), (-1, 0, y), (h - 1, h, y)):
        assert ((v[ok] > lo) & (v[ok] < hi)).sum() > 20         # partial border taps, each side
    assert ((x[ok] < -2) | (x[ok] > w + 1)).sum() > 100         # wholly outside: all fill


@pytest.mark.parametrize("interpolation", ["nearest", "linear", "cubic"])
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
@pytest.mark.parametrize("channels", [1, 3, 4])
def test_partial_border_taps_and_fill_match_reference(interpolation, dtype, channels, rng,
                                                      device):
    fill = BORDER_FILL[:channels] if channels > 1 else BORDER_FILL[0]
    u = Undistorter(BORDER_MODEL, SIZE, interpolation=interpolation, fill=fill, device=device)
    frame = _noise_frame(rng, dtype, channels)
    out = u(frame)
    expect = ref.remap(frame, u.map.astype(np.float64), interpolation, fill)
    if dtype == np.float32:
        np.testing.assert_allclose(out, expect, atol=2e-3 if interpolation == "cubic" else 1e-4)
    else:
        diff = np.abs(out.astype(np.float64) - ref.to_dtype(expect, dtype))
        assert diff.max() <= 1, f"max difference {diff.max()} levels"
    invalid = ~u.valid
    assert (out[invalid] == np.asarray(fill, dtype=out.dtype)).all()


# -- a huge centre -------------------------------------------------------------------------------
# RadialModel accepts any finite centre; with |c| > ~1.3e154 the kernel's
# rh = sqrt(dx^2 + dy^2) would overflow to inf where the host's hypot does not, and (int)(rh / dr)
# would index cells[] / table[] outside their buffers (kernels/radial_map.cl radial_map). Run in
# a subprocess so that a segfault cannot take the test session down.
HUGE_CENTRE = """
import numpy as np
from gpudist import RadialModel, Undistorter
try:
    u = Undistorter(RadialModel(({c}, {c}), [1.0]), (16, 12))
    m = u.map
    print("map ok", np.isfinite(m).all())
except (ValueError, TypeError) as exc:
    print("refused:", exc)
"""


@pytest.mark.parametrize("c", ["1e155", "1e200"])
def test_huge_centre_is_refused_or_handled_without_a_kernel_crash(c):
    res = subprocess.run([sys.executable, "-c", HUGE_CENTRE.format(c=c)], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, (f"interpreter died with return code {res.returncode} "
                                 f"(-11: SIGSEGV inside radial_map); stderr: {res.stderr[-500:]}")


# -- calls from several threads ----------------------------------------------------------------
# Two races the call lock closes: every call sets the arguments of the one cl.Kernel the engine
# caches (Engine.kernel) and then enqueues it, so another thread's set_args in between would run
# a call on that thread's buffers; and on devices without host-unified memory (discrete GPUs)
# the calls for one kind of frame share two staging buffers (Undistorter._buffers_for).
def _hammer(u, frames, expect, calls=60):
    """Indices of the frames for which one of ``calls`` concurrent calls per frame (one thread
    per frame) returned other pixels than ``expect``."""
    wrong = []

    def work(i):
        for _ in range(calls):
            if not np.array_equal(u(frames[i]), expect[i]):
                wrong.append(i)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(frames))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return wrong


@pytest.fixture
def four_frames(rng, device):
    """An Undistorter, four frames and their single-threaded outputs."""
    u = Undistorter(RadialModel((160, 120), [1.0, 0.0, 3e-6]), (320, 240), device=device)
    frames = [rng.integers(0, 256, (240, 320, 3), dtype=np.uint8) for _ in range(4)]
    return u, frames, [u(f).copy() for f in frames]


def test_concurrent_calls_through_staging_buffers_return_their_own_frame(four_frames,
                                                                           monkeypatch):
    """The path every discrete GPU takes (host_unified_memory false)."""
    u, frames, expect = four_frames
    monkeypatch.setattr(u.resampler, "zero_copy", False)
    wrong = _hammer(u, frames, expect)
    assert not wrong, f"{len(wrong)} of {4 * 60} concurrent calls returned wrong pixels"


def test_concurrent_zero_copy_calls_return_their_own_frame(four_frames):
    """PoCL's path: the shared kernel's arguments race (provoked by a short switch interval)."""
    u, frames, expect = four_frames
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        wrong = _hammer(u, frames, expect)
    finally:
        sys.setswitchinterval(old)
    assert not wrong, f"{len(wrong)} of {4 * 60} concurrent calls returned wrong pixels"
