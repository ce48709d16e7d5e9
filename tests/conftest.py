"""Shared fixtures: the OpenCL device (PoCL on CPU in CI), seeded data, the shared real data."""
from pathlib import Path

import numpy as np
import pytest

#: ../shared/data beside the project root; tests that need it skip when it is absent
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session", autouse=True)
def _no_binary_cache():
    """No kept program binaries in the suite (gpudist/cl/binaries.py): on a fresh machine
    writing them compiles every kernel of each program once more (PoCL); the cache's own tests
    (test_cl_runtime.py) set a folder of their own. Child processes inherit the setting."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GPUDIST_KERNEL_CACHE", "off")
        yield


@pytest.fixture(scope="session")
def device():
    """The DeviceInfo every engine in the suite uses (GPUDIST_DEVICE or the default)."""
    from gpudist.cl import choose_device
    return choose_device()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def shared_data():
    """Path of ../shared/data, or skip."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data not available ({SHARED_DATA} is absent)")
    return SHARED_DATA
