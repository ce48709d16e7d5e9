"""OpenCL device discovery and choice.

Default: the first GPU with float64, else the first CPU device with it (PoCL on a machine
without a GPU), else any device; a device whose compiler cannot build for its own CPU
(:func:`compiler_problem`) only when nothing else is there.
``GPUDIST_DEVICE`` overrides it: ``"P:D"`` (platform and device indices) or a substring of the
platform or device name, the platform's vendor or the device's version, case-insensitive
(``"pocl"``, ``"nvidia"``).
"""
import os
import re
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from ..errors import DeviceError

ENV_VAR = "GPUDIST_DEVICE"


@dataclass(frozen=True)
class DeviceInfo:
    """One OpenCL device with its indices, as listed by :func:`list_devices`."""
    platform_index: int
    device_index: int
    platform_name: str
    device_name: str
    kind: str              # "GPU", "CPU", "ACCELERATOR", ...
    compute_units: int
    global_mem_mib: int
    fp64: bool
    device: object         # the pyopencl.Device
    problem: str = ""      # why its compiler cannot build kernels (compiler_problem), or ""

    @property
    def spec(self):
        return f"{self.platform_index}:{self.device_index}"

    def describe(self):
        text = (f"[{self.spec}] {self.platform_name} / {self.device_name} ({self.kind}, "
                f"{self.compute_units} CU, {self.global_mem_mib} MiB, "
                f"fp64 {'yes' if self.fp64 else 'no'})")
        return f"{text}: UNUSABLE, {self.problem}" if self.problem else text


#: what to do when PoCL's own LLVM does not know the CPU (``make`` does it where it may)
SYSTEM_POCL = ("install the system's PoCL, whose CPU device targets a named kernel-library "
               "CPU instead (Debian/Ubuntu: apt-get install pocl-opencl-icd), or pick another "
               f"device with {ENV_VAR}")


def compiler_problem(version):
    """Why a device cannot build kernels, from its ``CL_DEVICE_VERSION``, or "".

    PoCL's CPU device compiles for the CPU its LLVM detects, named in the version string
    (``"OpenCL 3.0 PoCL HSTR: pthread-x86_64-unknown-linux-gnu-skylake-avx512"``). An LLVM
    older than the CPU (LLVM 14, in the pyopencl wheel's PoCL 3.0, on AMD family 26) names
    it ``generic``, which clang refuses as an x86 target: every build then fails with
    "unknown target CPU 'generic'" (pocl issues #512, #1049).

    >>> compiler_problem("OpenCL 3.0 PoCL HSTR: pthread-x86_64-unknown-linux-gnu-generic")[:30]
    "PoCL's LLVM does not know this"
    >>> compiler_problem("OpenCL 3.0 PoCL HSTR: pthread-x86_64-pc-linux-gnu-skylake-avx512")
    ''
    """
    hstr = version.partition("HSTR:")[2].split()
    if not hstr or not _GENERIC_X86.search(hstr[0]):
        return ""
    return ("PoCL's LLVM does not know this CPU (it would compile for target 'generic', "
            f"which clang refuses on x86); {SYSTEM_POCL}")


#: an x86 target triple whose CPU is 'generic', as PoCL's drivers name it: "pthread-" and
#: "basic-" (PoCL 3), "cpu-" and "cpu-minimal-" (PoCL 5 on)
_GENERIC_X86 = re.compile(r"(^|-)(x86_64|i[3-6]86)-.*-generic$")


def build_hint(device, log):
    """What to do about a build that failed on ``device`` (a pyopencl.Device) with ``log``:
    :data:`SYSTEM_POCL` where PoCL's CPU device refused its own CPU, else ""."""
    try:
        pocl_cpu = "PoCL" in device.version and bool(device.type & cl.device_type.CPU)
    except cl.Error:
        return ""
    return SYSTEM_POCL if pocl_cpu and "unknown target CPU" in log else ""


def _kind(device):
    t = device.type
    for flag, name in ((cl.device_type.GPU, "GPU"), (cl.device_type.CPU, "CPU"),
                       (cl.device_type.ACCELERATOR, "ACCELERATOR")):
        if t & flag:
            return name
    return "OTHER"


def list_devices():
    """All OpenCL devices of all platforms, as :class:`DeviceInfo`, in platform order."""
    try:
        platforms = cl.get_platforms()
    except cl.Error:  # no ICD loader or no platform at all
        return []
    found = []
    for pi, platform in enumerate(platforms):
        try:
            devices = platform.get_devices()
        except cl.Error:
            continue
        for di, dev in enumerate(devices):
            found.append(DeviceInfo(
                pi, di, platform.name.strip(), dev.name.strip(), _kind(dev),
                dev.max_compute_units, dev.global_mem_size // 2**20,
                bool(dev.double_fp_config), dev, compiler_problem(dev.version)))
    return found


_KIND_ORDER = ("GPU", "ACCELERATOR", "CPU")


def _default_rank(d):
    return (bool(d.problem), not d.fp64,
            _KIND_ORDER.index(d.kind) if d.kind in _KIND_ORDER else len(_KIND_ORDER))


def choose_device(spec=None):
    """The device to use: ``spec`` if given, else ``$GPUDIST_DEVICE``, else GPU before CPU.

    Parameters
    ----------
    spec : str or None
        ``"P:D"`` indices or a case-insensitive substring of "platform / device" (of the
        devices it names, the first whose compiler can build for its CPU).

    Returns
    -------
    DeviceInfo
    """
    devices = list_devices()
    if not devices:
        raise DeviceError("no OpenCL device found; expected at least PoCL's CPU device "
                          "(pip install 'pyopencl[pocl]')")
    if spec is None:
        spec = os.environ.get(ENV_VAR) or None
    if spec is None:
        # the map and moment kernels need float64: a device with it first, GPU before CPU;
        # one that cannot build kernels only when there is nothing else (min: first of equals)
        return min(devices, key=_default_rank)
    spec = str(spec).strip()
    if ":" in spec and all(part.strip().isdigit() for part in spec.split(":", 1)):
        pi, di = (int(p) for p in spec.split(":", 1))
        for d in devices:
            if (d.platform_index, d.device_index) == (pi, di):
                return d
    else:
        needle = spec.lower()
        named = [d for d in devices if needle in _names(d)]
        if named:                  # the first that can build kernels ("pocl": two PoCLs)
            return min(named, key=lambda d: bool(d.problem))
    listing = "\n  ".join(d.describe() for d in devices)
    raise DeviceError(f"{ENV_VAR}/device spec {spec!r} matches no device; expected 'P:D' "
                      f"indices or a name substring of one of:\n  {listing}")


def _names(d):
    """What a name spec is looked for in: platform, device, the platform's vendor and the
    device's version ("pocl" is in PoCL's vendor "The pocl project", not its platform name),
    lower case."""
    names = [d.platform_name, d.device_name]
    try:
        names += [d.device.platform.vendor, d.device.version]
    except (AttributeError, cl.Error):
        pass
    return " / ".join(names).lower()


_CHECK_SOURCE = "__kernel void twice(__global double *x) { x[get_global_id(0)] *= 2.0; }"


def check_device(info):
    """Build and run a small float64 kernel on ``info`` (a DeviceInfo); returns "" when it
    works, else what failed, in words (``gpudist devices --check``, run by ``make``). A
    device marked with a :func:`compiler_problem` is tried too: the build has the last
    word."""
    if not info.fp64:
        return "no float64 (the map and moment kernels need it)"
    try:
        ctx = cl.Context([info.device])
        queue = cl.CommandQueue(ctx)
        kernel = cl.Program(ctx, _CHECK_SOURCE).build().twice
        host = np.arange(64, dtype=np.float64)
        buf = cl.Buffer(ctx, cl.mem_flags.READ_WRITE | cl.mem_flags.COPY_HOST_PTR, hostbuf=host)
        kernel(queue, host.shape, None, buf)
        out = np.empty_like(host)
        cl.enqueue_copy(queue, out, buf)
    except cl.Error as exc:
        log = str(exc)
        errors = [line.strip() for line in log.splitlines() if "error:" in line]
        why = f"a test kernel failed: {(errors or log.strip().splitlines() or ['?'])[0]}"
        if info.problem:                       # foreseen: say why, with the log's words
            return f"{info.problem} ({why})"
        fix = build_hint(info.device, log)
        return f"{why}; {fix}" if fix else why
    if not np.array_equal(out, 2 * host):
        return "a test kernel gave wrong results"
    return ""
