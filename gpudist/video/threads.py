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
    ThreadBudget(cores=2, decoder=1, device=2, encoder=3)
    >>> ThreadBudget.for_cores(16)
    ThreadBudget(cores=16, decoder=8, device=16, encoder=24)
    """
    cores: int
    decoder: int
    device: int
    encoder: int

    @classmethod
    def for_cores(cls, cores=None):
        """The budget for ``cores`` (None: :func:`usable_cores`).

        Per 1080p H.264 frame on the 2-core test machine, under load: decode 11.5 ms of CPU,
        undistort 25-30 ms (10-14 ms since remap_plane_block), x264 veryfast 55 ms. The
        encoder, the stage that bounds the pipeline (busy 94% of the wall time), gets what
        x264 takes alone: 1.5 threads per core (its frame threads wait on each other's
        reference rows). The device stage is serial (frames in order, two in flight), so its
        kernels should end as soon as possible: PoCL keeps a worker per core, idle workers
        sleep; with one worker the stage held the encoder up (its share of the wall time rose
        from about 50% to about 80%).
        The decoder, the lightest stage, gets half the cores, not FFmpeg's cores + 1 frame
        threads (one thread keeps up: busy 44% of the wall time).
        """
        n = usable_cores() if cores is None else int(cores)
        if n < 1:
            raise ValueError(f"cores: expected a positive integer, got {cores!r}")
        return cls(n, max(1, n // 2), n, n + n // 2)

    def claim_device_threads(self):
        """Ask PoCL for ``device`` worker threads (``POCL_MAX_PTHREAD_COUNT``) unless the
        environment already says; it takes effect only if no OpenCL platform has been
        initialised in this process yet. Returns the value in force."""
        return os.environ.setdefault(POCL_THREADS, str(self.device))
