"""The inputs of a batch (files, folders, glob patterns) expanded in order, and their outputs
DIR/<name>, refused up front when two inputs share a name or an output would be an input."""
import glob
import os
from pathlib import Path

from .._checks import as_path
from .single import MEDIA_SUFFIXES

#: the manifest's name in the output folder (an input of that name would be overwritten by it)
MANIFEST = "manifest.jsonl"


def _folder_files(folder):
    """The images and videos directly in ``folder`` (not hidden, by suffix), sorted."""
    return sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")
                  and p.suffix.lower() in MEDIA_SUFFIXES)


def expand_inputs(items):
    """Files, in the order given, from ``items``: a file is taken as it is (a missing one too:
    its manifest row says so), a folder gives its images and videos (not recursively), a
    pattern with ``*?[`` that names no file gives its sorted matches. A file named twice is
    taken once.

    Raises ValueError for a pattern that matches nothing or when no file is left.
    """
    if isinstance(items, (str, bytes, os.PathLike)):
        items = [items]
    files, seen = [], set()
    for item in items:
        path = as_path(item, "files")
        if path.is_dir():
            found = _folder_files(path)
        elif path.exists() or not glob.has_magic(str(path)):
            found = [path]
        else:
            found = sorted(Path(m) for m in glob.glob(str(path)) if Path(m).is_file())
            if not found:
                raise ValueError(f"{item}: expected files matching this pattern, found none")
        for f in found:
            real = os.path.realpath(f)
            if real not in seen:
                seen.add(real)
                files.append(f)
    if not files:
        raise ValueError(f"expected images or videos (by suffix: "
                         f"{', '.join(sorted(MEDIA_SUFFIXES))}) in {list(map(str, items))}, "
                         "found none")
    return files


def _identity(path):
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def output_paths(inputs, out_dir, protected=()):
    """``out_dir / input.name`` for every input, after checking that no two inputs share a
    name, that none is named like the manifest, and that no output is an input or a file of
    ``protected`` (the model file) by path, symlink or hard link (inputs are never written).
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"-o {out_dir}: is a file; expected a folder for several inputs")
    by_name = {}
    for src in inputs:
        other = by_name.setdefault(src.name, src)
        if other is not src:
            raise ValueError(f"{other} and {src} would both be written as {out_dir / src.name}; "
                             "expected inputs of distinct names")
        if src.name == MANIFEST:
            raise ValueError(f"{src}: its output would be the batch's {out_dir / MANIFEST}; "
                             "expected an input of another name")
    kept = list(inputs) + [Path(p) for p in protected]
    reals = {os.path.realpath(p): p for p in kept}
    idents = {i: p for p in kept if (i := _identity(p)) is not None}
    dsts = []
    for src in inputs:
        dst = out_dir / src.name
        hit = reals.get(os.path.realpath(dst)) or idents.get(_identity(dst))
        if hit is not None:
            raise ValueError(f"-o {out_dir}: {dst} is the input {hit}; expected another "
                             "folder (inputs are never written)")
        dsts.append(dst)
    return dsts
