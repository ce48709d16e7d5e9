"""Host memory for large maps, recycled: the memory of a map nobody holds any more goes to the
next map of its size instead of back to the system.

A map of 4K frames (66 MB) is above glibc's largest mmap threshold (32 MiB): each new one is
fresh pages from the kernel, and their first-touch faults cost 30-60 ms on this machine, as
much as computing the map. Smaller arrays come from the heap, already reused: they are not
pooled.
"""
import threading

import numpy as np

#: arrays of at least this many bytes are recycled (glibc's largest mmap threshold)
MIN_BYTES = 32 << 20
#: free blocks kept at most (the oldest goes first)
MAX_FREE = 2

_free = []          # raw uint8 blocks no array uses
_lock = threading.Lock()


class _Block:
    """Owner of a raw block while arrays use it (numpy keeps it as their base); the block
    returns to the pool when the last of them goes."""

    def __init__(self, raw, shape, dtype):
        self.raw = raw
        self.__array_interface__ = {"shape": tuple(shape), "typestr": np.dtype(dtype).str,
                                    "data": (raw.ctypes.data, False), "version": 3}

    def __del__(self):
        with _lock:
            _free.append(self.raw)
            del _free[:-MAX_FREE]


def empty(shape, dtype):
    """An uninitialised C-contiguous array, like ``np.empty``; at least :data:`MIN_BYTES` of
    it come from the free blocks when one of that size is there."""
    nbytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
    if nbytes < MIN_BYTES:
        return np.empty(shape, dtype)
    with _lock:
        found = next((i for i, b in enumerate(_free) if b.nbytes == nbytes), None)
        raw = _free.pop(found) if found is not None else None
    if raw is None:
        raw = np.empty(nbytes, np.uint8)
    return np.asarray(_Block(raw, shape, dtype))
