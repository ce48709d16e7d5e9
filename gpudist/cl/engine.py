"""The engine base class: one device, its context and queue, its programs and its buffers.

After silx's ``OpenclProcessing``: the subclasses (Undistorter, LineMoments, ...) keep their device
buffers resident and call their kernels through this layer; none of them creates contexts.
"""
import os
import threading

import numpy as np
import pyopencl as cl

from ..errors import DeviceError
from . import recycled
from .device import ENV_VAR, DeviceInfo, choose_device
from .program import build_program

_contexts = {}
_contexts_lock = threading.Lock()
_thread_kernels = threading.local()
_thread_engines = threading.local()


def default_context(device=None):
    """The shared in-process context of ``device`` (a spec string, a DeviceInfo or None for the
    default choice); returns ``(DeviceInfo, pyopencl.Context)``."""
    info = device if isinstance(device, DeviceInfo) else choose_device(device)
    key = (info.platform_index, info.device_index)
    with _contexts_lock:
        ctx = _contexts.get(key)
        if ctx is None:
            ctx = _contexts[key] = cl.Context([info.device])
    return info, ctx


class Engine:
    """Owns a device, its context, one in-order queue and the programs a subclass builds.

    Parameters
    ----------
    device : str, DeviceInfo or None
        Which device (see :func:`gpudist.cl.choose_device`); None: ``$GPUDIST_DEVICE`` or the
        default choice.
    profile : bool
        Record the duration of every kernel run through :meth:`run` in ``self.events`` (kept
        until cleared: meant for measuring, not for long runs).
    like : Engine or None
        Work beside this engine: its device, context, queue and profile record (one in-order
        queue: what it enqueued is done before what this engine enqueues). A profiling engine
        beside a non-profiling one gets its own queue. ``device`` is then ignored.
    """

    def __init__(self, device=None, profile=False, like=None):
        if like is None:
            self.device_info, self.context = default_context(device)
        else:
            self.device_info, self.context = like.device_info, like.context
        self.device = self.device_info.device
        self.has_fp64 = self.device_info.fp64
        if like is not None and (like.profile or not profile):
            self.queue, self.profile, self.events = like.queue, like.profile, like.events
            return
        props = cl.command_queue_properties.PROFILING_ENABLE if profile else 0
        self.queue = cl.CommandQueue(self.context, properties=props)
        self.profile = bool(profile)
        self.events = []

    # -- programs ---------------------------------------------------------------------------
    def program(self, name, **defines):
        """The cached program of kernel file ``name`` built with ``-D`` ``defines``."""
        return build_program(self.context, name, defines)

    def kernel(self, file, name, **defines):
        """Kernel ``name`` of file ``file`` built with ``defines``. Kernel objects carry their
        arguments, so each thread has its own, shared by the engines of that context it runs
        (creating one costs ~0.2 ms: a new engine reuses them)."""
        cache = _thread_kernels.__dict__.setdefault("cache", {})
        key = (self.context.int_ptr, file, name, tuple(sorted(defines.items())))
        kern = cache.get(key)
        if kern is None:
            kern = cache[key] = cl.Kernel(self.program(file, **defines), name)
        return kern

    def require_fp64(self, what):
        """Raise DeviceError unless the device computes in float64 (``what`` needs it)."""
        if not self.has_fp64:
            raise DeviceError(f"{what} needs float64, which {self.device_info.describe()} "
                              "lacks; expected a device with cl_khr_fp64 (see `gpudist devices`, "
                              "choose one with GPUDIST_DEVICE)")

    def run(self, kernel, global_size, local_size, *args, label=None, wait_for=None):
        """Enqueue ``kernel`` (a pyopencl.Kernel) with ``args`` (none given: those already set
        on it) and return its event."""
        if args:
            kernel.set_args(*args)
        event = cl.enqueue_nd_range_kernel(self.queue, kernel, global_size, local_size,
                                           wait_for=wait_for)
        if self.profile:
            self.events.append((label or kernel.function_name, event))
        return event

    def log_profile(self):
        """Kernel durations recorded so far, in ms: a list of (label, ms)."""
        out = []
        for label, event in self.events:
            event.wait()
            out.append((label, (event.profile.end - event.profile.start) * 1e-6))
        return out

    # -- buffers ----------------------------------------------------------------------------
    def to_device(self, array):
        """A read-only device buffer holding a copy of ``array``."""
        array = np.ascontiguousarray(array)
        mf = cl.mem_flags
        return cl.Buffer(self.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=array)

    def empty(self, nbytes):
        """An uninitialised read-write device buffer of ``nbytes`` (at least 1)."""
        return cl.Buffer(self.context, cl.mem_flags.READ_WRITE, size=max(int(nbytes), 1))

    def host_backed(self, shape, dtype):
        """``(array, buffer)``: a read-write device buffer for an array of ``shape`` and
        ``dtype``. On host-unified devices (PoCL on the CPU) the buffer wraps a fresh numpy
        ``array`` (no copy either way, and memory from the host's allocator, reused as
        numpy's is, large arrays through :mod:`gpudist.cl.recycled`); elsewhere ``array`` is
        None and the buffer is device memory."""
        if not self.device.host_unified_memory:
            return None, self.empty(int(np.prod(shape)) * np.dtype(dtype).itemsize)
        array = recycled.empty(shape, dtype)
        mf = cl.mem_flags
        return array, cl.Buffer(self.context, mf.READ_WRITE | mf.USE_HOST_PTR, hostbuf=array)

    def finish(self):
        self.queue.finish()


def round_up(n, multiple):
    """Smallest multiple of ``multiple`` that is >= n."""
    return (int(n) + multiple - 1) // multiple * multiple


def reduction_work_group(lanes, local_mem_bytes, largest):
    """The largest power of two <= ``largest`` whose local reduction buffer, ``lanes`` 8-byte
    values per work-item, fits in ``local_mem_bytes``."""
    wg = 1 << (max(int(largest), 1).bit_length() - 1)
    while wg > 1 and lanes * wg * 8 > local_mem_bytes:
        wg //= 2
    return wg


def thread_engine(cls, device=None):
    """The calling thread's engine of class ``cls`` (an Engine taking the device first) for
    ``device`` (as for :class:`Engine`; None: ``$GPUDIST_DEVICE`` or the default), created on
    first use and reused by every later call with the same class and device."""
    cache = _thread_engines.__dict__.setdefault("cache", {})
    key = (cls, (device.platform_index, device.device_index) if isinstance(device, DeviceInfo)
           else (device, os.environ.get(ENV_VAR)))
    eng = cache.get(key)
    if eng is None:
        info = device if isinstance(device, DeviceInfo) else choose_device(device)
        eng = cache[key] = cls(info)
    return eng
