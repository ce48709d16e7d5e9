"""gpudist.cl.recycled: the host memory of large maps goes to the next map of its size once no
array uses it, and never while one does."""
import numpy as np

from gpudist.cl import recycled


def test_a_released_block_is_reused_and_a_held_one_never(monkeypatch):
    monkeypatch.setattr(recycled, "MIN_BYTES", 1 << 16)
    monkeypatch.setattr(recycled, "_free", [])
    a = recycled.empty((64, 128, 2), np.float32)
    view = a[3:, 5:]
    addr = a.ctypes.data
    del a
    b = recycled.empty((64, 128, 2), np.float32)       # the first is still seen by ``view``
    assert b.ctypes.data != addr and b.shape == (64, 128, 2) and b.flags.c_contiguous
    del view
    c = recycled.empty((128, 64, 2), np.float32)       # same bytes, another shape
    assert c.ctypes.data == addr and c.shape == (128, 64, 2) and c.dtype == np.float32
    c[:] = 1.0
    assert recycled.empty((8, 8), np.float32).base is None          # small: plain numpy
    del b, c
    assert len(recycled._free) == recycled.MAX_FREE
