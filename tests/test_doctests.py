"""The examples in the package's docstrings run and print what they show.

Every module with a ``>>>`` example is collected; examples that need a file the reader supplies
(a photo, a video) are marked ``+SKIP`` in their docstring, the others must pass as written.
"""
import doctest
import importlib
import pkgutil
from pathlib import Path

import pytest

import gpudist

_ROOT = Path(gpudist.__file__).parent


def _modules_with_examples():
    names = []
    for info in pkgutil.walk_packages([str(_ROOT)], prefix="gpudist."):
        rel = info.name.split(".")[1:]
        path = _ROOT.joinpath(*rel)
        path = path / "__init__.py" if info.ispkg else path.with_suffix(".py")
        if path.is_file() and ">>>" in path.read_text(encoding="utf-8"):
            names.append(info.name)
    return names


MODULES = _modules_with_examples()


def test_the_examples_are_found():
    assert "gpudist.models.camera" in MODULES and len(MODULES) >= 10


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)              # an example that writes a file writes it here
    module = importlib.import_module(name)
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    result = doctest.testmod(module, optionflags=flags, report=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed"
