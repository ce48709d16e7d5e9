"""Writing files atomically: to a temporary path beside the destination, moved into place on
success (without replacing a file that appeared meanwhile, unless asked), so that a failed or
interrupted write leaves no half-written file and two writers never silently replace each
other. Temporary names carry the writer's process id: a later run removes those whose process
is gone (:func:`sweep_stale`, or :func:`sweep_stale_folder` for a whole output folder), and
:func:`remove_live_temps` removes this process's own (the CLI calls it on every signal)."""
import ctypes
import errno
import os
import re
import threading
from pathlib import Path

#: ``.STEM.gpudist-PID-TID.SUFFIX``: the temporary names of :func:`temp_beside`
_TEMP_RE = re.compile(r"^\.(?P<stem>.*)\.gpudist-(?P<pid>\d+)-(?P<tid>\d+)(?P<suffix>.*)$")
_live = set()
_live_lock = threading.Lock()


def temp_beside(path):
    """A temporary path in ``path``'s folder with its suffix (writers pick the format by it),
    unique per process and thread; registered until :func:`commit` or :func:`discard`."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.gpudist-{os.getpid()}-{threading.get_ident()}"
                         f"{path.suffix}")
    with _live_lock:
        _live.add(tmp)
    return tmp


def discard(tmp):
    """Remove the temporary file ``tmp`` (if any) and forget it."""
    Path(tmp).unlink(missing_ok=True)
    with _live_lock:
        _live.discard(Path(tmp))


def remove_live_temps():
    """Remove every temporary file of this process not yet committed (signal clean-up)."""
    with _live_lock:
        temps = list(_live)
    for tmp in temps:
        try:
            discard(tmp)
        except OSError:
            pass


def _pid_alive(pid):
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def sweep_stale(path):
    """Remove the temporary files left beside ``path`` by runs whose process is gone (killed
    before their clean-up); returns the removed paths."""
    path = Path(path)
    prefix = f".{path.stem}.gpudist-"
    return _sweep(path.parent, prefix,
                  lambda m: m["stem"] == path.stem and m["suffix"] == path.suffix)


def sweep_stale_folder(folder):
    """:func:`sweep_stale` for every file of ``folder`` at once (one listing: a batch of N
    outputs sweeps its folder once, not N times); returns the removed paths."""
    return _sweep(Path(folder), ".", lambda m: True)


def _sweep(folder, prefix, wanted):
    """Remove the temporary names in ``folder`` that start with ``prefix``, match ``wanted``
    (a predicate of the name's match) and whose writer's process is gone."""
    removed = []
    try:
        # names only, filtered by their prefix before the pattern
        names = [n for n in os.listdir(folder) if n.startswith(prefix)]
    except OSError:
        return removed
    for name in names:
        m = _TEMP_RE.match(name)
        if m is None or not wanted(m) or _pid_alive(int(m["pid"])):
            continue
        entry = folder / name
        try:
            entry.unlink()
            removed.append(entry)
        except OSError:
            pass
    return removed


def _rename_noreplace(src, dst):
    """renameat2(RENAME_NOREPLACE) (Linux); OSError(ENOTSUP) where it is missing."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        raise OSError(errno.ENOTSUP, "renameat2 unavailable") from None
    at_fdcwd, rename_noreplace = -100, 1
    if fn(at_fdcwd, os.fsencode(src), at_fdcwd, os.fsencode(dst), rename_noreplace) != 0:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err), str(dst))


def _appeared(dst):
    return FileExistsError(errno.EEXIST, f"{dst}: appeared while this run was writing it (another "
                           "writer?); it was not replaced", str(dst))


def commit(tmp, dst, overwrite=True):
    """Move the finished ``tmp`` to ``dst``. With ``overwrite`` False a file that exists at
    ``dst`` (even one that appeared during the write) is never replaced: FileExistsError,
    and ``tmp`` is removed (hard link, else renameat2(RENAME_NOREPLACE), else a last check)."""
    tmp, dst = Path(tmp), Path(dst)
    try:
        if overwrite:
            os.replace(tmp, dst)
            return dst
        try:
            os.link(tmp, dst)
        except FileExistsError:
            raise _appeared(dst) from None
        except OSError:                      # no hard links here (FAT, some network mounts)
            try:
                _rename_noreplace(tmp, dst)
            except FileExistsError:
                raise _appeared(dst) from None
            except OSError:
                if os.path.lexists(dst):
                    raise _appeared(dst) from None
                os.replace(tmp, dst)
        return dst
    finally:
        discard(tmp)


def write_text(path, text, overwrite=True):
    """Write ``text`` to ``path`` atomically (``overwrite`` as :func:`commit`)."""
    path = Path(path)
    tmp = temp_beside(path)
    try:
        tmp.write_text(text)
        commit(tmp, path, overwrite)
    finally:
        discard(tmp)
