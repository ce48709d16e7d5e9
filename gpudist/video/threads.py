"""The thread budget of a video job: how many threads the decoder, the device's workers (PoCL
on the CPU) and the encoder get, chosen from the cores this process may use, so that the
stages share the cores instead of fighting over them."""
import os
from dataclasses import dataclass

#: PoCL's CPU device reads this when the OpenCL platform is first initialised
POCL_THREADS = "POCL_MAX_PTHREAD_COUNT"


def usable_cores():
    """The cores this process may run on (its affinity mask), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class ThreadBudget:
    """Threads per stage. ``decoder`` and ``encoder`` are FFmpeg thread counts; ``device``
    the worker threads of a CPU OpenCL device (PoCL), which a GPU does not use.

    >>> ThreadBudget.for_cores(2)
    ThreadBudget(cores=2, decoder=1, device=1, encoder=2)
    >>> ThreadBudget.for_cores(16)
    ThreadBudget(cores=16, decoder=4, device=4, encoder=16)
    """
    cores: int
    decoder: int
    device: int
    encoder: int

    @classmethod
    def for_cores(cls, cores=None):
        """The budget for ``cores`` (None: :func:`usable_cores`).

        The encoder does most of the work (x264 veryfast at 1080p: about four times the
        decoder's and the resampler's together), so it gets one thread per core and nothing
        more (FFmpeg's own choice, 1.5 per core, only adds switching); the decoder and the
        device a quarter of the cores each (at least one): they then finish their share of
        a frame while the encoder's threads wait on each other, instead of preempting them.
        """
        n = usable_cores() if cores is None else int(cores)
        if n < 1:
            raise ValueError(f"cores: expected a positive integer, got {cores!r}")
        quarter = max(1, n // 4)
        return cls(n, quarter, quarter, n)

    def claim_device_threads(self):
        """Ask PoCL for ``device`` worker threads (``POCL_MAX_PTHREAD_COUNT``) unless the
        environment already says; it takes effect only if no OpenCL platform has been
        initialised in this process yet. Returns the value in force."""
        return os.environ.setdefault(POCL_THREADS, str(self.device))
