"""Shared timing helper for the benchmarks: interleaved runs, warm-up, medians, JSON results.

Each workload is a zero-argument callable that completes its work before returning (device work
ends with ``queue.finish()`` inside the callable, so it is inside the timed region).
"""
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def interleaved(workloads, repeats=15, warmup=3, before=None, alternate=False):
    """Time ``workloads`` ({name: callable}) round-robin; returns {name: [ms, ...]}.
    ``before``, if given, is called before each timed call, outside the timing; with
    ``alternate`` every second round runs in the reverse order (ABBA: a drift of the
    machine's speed, or a cost one run leaves to the next, falls on each side alike)."""
    for _ in range(warmup):
        for fn in workloads.values():
            fn()
    times = {name: [] for name in workloads}
    for r in range(repeats):
        order = list(workloads.items())
        for name, fn in (order[::-1] if alternate and r % 2 else order):
            if before is not None:
                before()
            t0 = time.perf_counter()
            fn()
            times[name].append((time.perf_counter() - t0) * 1e3)
    return times


def medians(times):
    return {name: statistics.median(v) for name, v in times.items()}


def environment(device_info=None):
    """Versions and machine facts recorded with every result."""
    import numpy
    env = {"python": sys.version.split()[0], "numpy": numpy.__version__,
           "machine": platform.machine(), "cpus": os.cpu_count(),
           "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    try:
        import pyopencl
        env["pyopencl"] = pyopencl.VERSION_TEXT
    except ImportError:
        pass
    try:
        import cv2
        env["opencv"] = cv2.__version__
    except ImportError:
        pass
    if device_info is not None:
        env["device"] = device_info.describe()
    return env


def report(title, med, baseline=None):
    """Print medians in ms, and each as a ratio to ``baseline`` (a name in ``med``)."""
    print(f"\n{title}")
    for name, ms in med.items():
        ratio = f"  {ms / med[baseline]:6.2f}x {baseline}" if baseline and name != baseline else ""
        print(f"  {name:<40s} {ms:9.3f} ms{ratio}")


def write_json(name, payload):
    """Write ``payload`` to bench/results/<name>.json and return the path."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(payload, indent=2, default=float) + "\n")
    print(f"\nwrote {path}")
    return path
