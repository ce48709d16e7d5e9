"""The package and its models load without an OpenCL driver; the lazy names resolve."""
import ast
import os
import subprocess
import sys
from pathlib import Path

import gpudist

ROOT = Path(__file__).resolve().parents[1]

# pyopencl made unimportable, then the package, a model file and the lazy table's entries
# that need no device are used; the script prints whether pyopencl was ever imported
NO_OPENCL = """
import sys
sys.modules["pyopencl"] = None
import gpudist
model = gpudist.RadialModel.load(sys.argv[1])
assert model == gpudist.RadialModel((640, 480), [1.0, 0.0, 1e-7])
gpudist.CameraModel
gpudist.FisheyeModel
gpudist.GpudistError
try:
    gpudist.Undistorter
except ImportError:
    print("Undistorter needs pyopencl")
print("pyopencl loaded:", "pyopencl" in sys.modules and sys.modules["pyopencl"] is not None)
"""


def test_package_and_model_json_load_without_opencl(tmp_path):
    path = tmp_path / "model.json"
    gpudist.RadialModel((640, 480), [1.0, 0.0, 1e-7]).save(path)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run([sys.executable, "-c", NO_OPENCL, str(path)], capture_output=True,
                         text=True, env=env, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "pyopencl loaded: False" in res.stdout
    assert "Undistorter needs pyopencl" in res.stdout


def test_every_public_name_resolves():
    for name in gpudist.__all__:
        assert getattr(gpudist, name) is not None, name
    assert set(gpudist.__all__) <= set(dir(gpudist))


def test_lazy_names_come_from_their_module():
    import importlib
    for name, module in gpudist._LAZY.items():
        owner = importlib.import_module(module, "gpudist")
        assert getattr(gpudist, name) is getattr(owner, name), name


def test_stub_declares_exactly_the_public_names():
    tree = ast.parse((ROOT / "gpudist" / "__init__.pyi").read_text())
    declared = {alias.asname for node in tree.body if isinstance(node, ast.ImportFrom)
                for alias in node.names}
    declared |= {node.target.id for node in tree.body if isinstance(node, ast.AnnAssign)}
    assert declared - {"__all__"} == set(gpudist.__all__)
