"""The OpenCL layer: device choice, include inlining, program cache, build errors."""
import hashlib

import pyopencl as cl
import pytest

from gpudist import KernelBuildError
from gpudist.cl import Engine, build_program, choose_device, default_context, kernel_source, \
    list_devices
from gpudist.cl.program import kernels_dir
from gpudist.errors import DeviceError


def test_pocl_cpu_device_is_present():
    names = [f"{d.platform_name} {d.device_name}".lower() for d in list_devices()]
    assert any("portable computing language" in n or "pocl" in n for n in names), names


def test_env_override_by_index_and_name(monkeypatch):
    first = list_devices()[0]
    monkeypatch.setenv("GPUDIST_DEVICE", first.spec)
    assert choose_device().spec == first.spec
    monkeypatch.setenv("GPUDIST_DEVICE", first.device_name[:6].upper())
    assert choose_device().device_name == first.device_name


def test_env_override_unknown_lists_devices(monkeypatch):
    monkeypatch.setenv("GPUDIST_DEVICE", "no-such-device-anywhere")
    with pytest.raises(DeviceError, match="matches no device"):
        choose_device()
    monkeypatch.setenv("GPUDIST_DEVICE", "7:9")
    with pytest.raises(DeviceError, match="P:D"):
        choose_device()


def test_includes_are_inlined_once_with_line_directives():
    src = kernel_source("radial_map.cl")
    assert '#include "common.clh"' not in src
    assert src.count("#define GPUDIST_COMMON_CLH") == 1
    assert '#line 1 "common.clh"' in src and '#line 1 "radial_map.cl"' in src


def test_every_kernel_file_builds():
    from gpudist.calib.corner_sums import CornerSums
    _, ctx = default_context()
    # files whose build options have no defaults (an #error names what is missing)
    required = {"corners.cl": CornerSums().defines()}
    for path in sorted(kernels_dir().glob("*.cl")):
        build_program(ctx, path.name, required.get(path.name))
    with pytest.raises(KernelBuildError, match="building corners.cl") as info:
        build_program(ctx, "corners.cl")
    assert "corners.cl needs REAL_DOUBLE" in info.value.log


def test_program_cache_returns_same_program():
    _, ctx = default_context()
    a = build_program(ctx, "remap.cl", {"CHANNELS": 3})
    b = build_program(ctx, "remap.cl", {"CHANNELS": 3})
    c = build_program(ctx, "remap.cl", {"CHANNELS": 4})
    assert a is b and a is not c


def _kept(folder):
    return sorted(p.name for p in folder.rglob("*") if p.is_file())


def test_programs_are_kept_on_disk_across_processes(tmp_path, monkeypatch):
    from gpudist.cl import binaries, program
    _, ctx = default_context()
    monkeypatch.setenv("GPUDIST_KERNEL_CACHE", str(tmp_path))
    monkeypatch.setattr(program, "_cache", {})          # as in a new process
    first = build_program(ctx, "remap.cl", {"CHANNELS": 3})
    assert len(_kept(tmp_path)) == 1 and _kept(tmp_path)[0].endswith(".bin")
    monkeypatch.setattr(program, "_cache", {})
    loads = []
    real_load = binaries.load
    monkeypatch.setattr(binaries, "load", lambda *a: loads.append(real_load(*a)) or loads[-1])
    again = build_program(ctx, "remap.cl", {"CHANNELS": 3})
    assert loads and loads[0] is again and again is not first
    assert isinstance(again.pack_map, cl.Kernel)
    assert len(_kept(tmp_path)) == 1                    # no temporary left beside it


def test_a_corrupt_kept_binary_is_rebuilt_from_source(tmp_path, monkeypatch):
    from gpudist.cl import program
    _, ctx = default_context()
    monkeypatch.setenv("GPUDIST_KERNEL_CACHE", str(tmp_path))
    monkeypatch.setattr(program, "_cache", {})
    build_program(ctx, "remap.cl", {"CHANNELS": 3})
    (kept,) = tmp_path.rglob("*.bin")
    good = kept.read_bytes()
    assert hashlib.sha256(good[32:]).digest() == good[:32]
    junk = b"not a binary"
    # damaged (its digest fails: never handed to the driver), then refused by the driver
    for damaged in (good[:-1], hashlib.sha256(junk).digest() + junk):
        kept.write_bytes(damaged)
        monkeypatch.setattr(program, "_cache", {})
        assert isinstance(build_program(ctx, "remap.cl", {"CHANNELS": 3}).pack_map, cl.Kernel)
        assert kept.read_bytes() == good                # replaced by the rebuilt one


def test_kernel_cache_off_keeps_nothing(tmp_path, monkeypatch):
    from gpudist.cl import binaries, program
    _, ctx = default_context()
    monkeypatch.setenv("GPUDIST_KERNEL_CACHE", "off")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(program, "_cache", {})
    assert binaries.cache_dir() is None
    assert isinstance(build_program(ctx, "remap.cl", {"CHANNELS": 3}).pack_map, cl.Kernel)
    assert _kept(tmp_path) == []
    monkeypatch.delenv("GPUDIST_KERNEL_CACHE")
    assert binaries.cache_dir() == tmp_path / "gpudist" / "kernels"


def test_build_failure_carries_log():
    _, ctx = default_context()
    with pytest.raises(KernelBuildError) as info:
        build_program(ctx, "remap.cl", {"PIXEL_T": "not_a_type"})
    assert "not_a_type" in info.value.log or "error" in info.value.log.lower()
    assert "-DPIXEL_T=not_a_type" in info.value.options


def test_engine_kernel_is_reused():
    e = Engine()
    k1 = e.kernel("remap.cl", "pack_map")
    assert e.kernel("remap.cl", "pack_map") is k1
    assert isinstance(k1, cl.Kernel)


def test_cli_devices_lists_choice(capsys, monkeypatch):
    from gpudist.cli import main
    monkeypatch.delenv("GPUDIST_DEVICE", raising=False)
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    assert "*" in out and "gpudist uses" in out
    monkeypatch.setenv("GPUDIST_DEVICE", "no-such-device-anywhere")
    assert main(["devices"]) == 2
    captured = capsys.readouterr()
    assert "matches no device" in captured.err and "Portable" in captured.out


def test_default_choice_prefers_float64(monkeypatch):
    """A GPU without float64 is passed over for a device that has it."""
    import dataclasses

    from gpudist.cl import device as dev
    real = dev.list_devices()[0]
    gpu32 = dataclasses.replace(real, kind="GPU", fp64=False, device_name="gpu32")
    monkeypatch.setattr(dev, "list_devices", lambda: [gpu32, real])
    monkeypatch.delenv("GPUDIST_DEVICE", raising=False)
    assert dev.choose_device() is real
    monkeypatch.setattr(dev, "list_devices", lambda: [gpu32])
    assert dev.choose_device() is gpu32       # no choice: the build will say what is missing


def test_engine_requires_fp64_names_it():
    from gpudist.errors import DeviceError
    e = Engine()
    e.has_fp64 = False
    with pytest.raises(DeviceError, match="needs float64"):
        e.require_fp64("the distortion map")


def test_include_with_trailing_comment():
    from gpudist.cl.program import _INCLUDE
    assert _INCLUDE.match('#include "common.clh"  // helpers').group(1) == "common.clh"


def test_compiler_problem_reads_pocl_target_cpu():
    """PoCL's device version names the CPU it compiles for; 'generic' on x86 means every build
    fails (LLVM older than the CPU), a named CPU or another device means nothing."""
    from gpudist.cl.device import compiler_problem
    bad = compiler_problem("OpenCL 3.0 PoCL HSTR: pthread-x86_64-unknown-linux-gnu-generic")
    assert "does not know this CPU" in bad and "pocl-opencl-icd" in bad
    for driver in ("basic", "cpu", "cpu-minimal"):     # PoCL 3 and PoCL 5 on
        assert compiler_problem(f"OpenCL 3.0 PoCL HSTR: {driver}-x86_64-pc-linux-gnu-generic")
    for fine in ("OpenCL 3.0 PoCL HSTR: pthread-x86_64-pc-linux-gnu-skylake-avx512",
                 "OpenCL 3.0 PoCL HSTR: pthread-aarch64-unknown-linux-gnu-generic",
                 "OpenCL 3.0 CUDA", "OpenCL 1.2 "):
        assert compiler_problem(fine) == ""


def test_default_choice_passes_over_a_device_that_cannot_build(monkeypatch):
    import dataclasses

    from gpudist.cl import device as dev
    real = dev.choose_device()
    broken = dataclasses.replace(real, device_name="broken", problem="cannot build")
    monkeypatch.setattr(dev, "list_devices", lambda: [broken, real])
    monkeypatch.delenv("GPUDIST_DEVICE", raising=False)
    assert dev.choose_device() is real
    assert "UNUSABLE, cannot build" in broken.describe()
    assert dev.check_device(broken) == ""     # the build has the last word: it works
    assert dev.choose_device(real.platform_name[:8]) is real   # a name both carry
    assert dev.choose_device(broken.spec) is broken            # indices: that one
    monkeypatch.setattr(dev, "list_devices", lambda: [broken])
    assert dev.choose_device() is broken      # nothing else: its build errors will say why


def test_devices_check_runs_a_kernel_on_the_chosen_device(capsys):
    from gpudist.cli import main
    assert main(["devices", "--check"]) == 0
    assert "built and ran a float64 test kernel" in capsys.readouterr().out


def test_pocl_names_a_pocl_device_and_a_device_that_cannot_build_says_why():
    """"pocl" is in PoCL's vendor, not its platform name; a device whose compiler refuses
    its CPU (where this machine has one: the wheel's PoCL on a CPU its LLVM does not know)
    fails the check with the compiler's words and the fix."""
    from gpudist.cl.device import check_device
    assert "pocl" in choose_device("pocl").device.platform.vendor.lower()
    for d in list_devices():
        if d.problem:
            why = check_device(d)
            assert "unknown target CPU" in why and "pocl-opencl-icd" in why
