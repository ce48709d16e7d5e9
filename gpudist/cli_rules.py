"""The rules every ``gpudist`` verb shares: exit statuses, which output paths are accepted
(an input is never written, an existing file only with ``--overwrite``, two outputs never
share a path) and the clean-up on signals (no temporary file is left behind)."""
import os
import signal
from contextlib import contextmanager
from pathlib import Path

from ._atomic import remove_live_temps, sweep_stale, sweep_stale_folder
from ._checks import as_output_path

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_UNDETERMINED = 3
EXIT_FILES_FAILED = 4
EXIT_INTERRUPTED = 130
EXIT_HELP = ("exit status: 0 done; 2 bad input (the message says which); 3 the result is "
             "undetermined (fit); 4 some files of a batch failed (undistort IN... -o DIR/: see "
             "DIR/manifest.jsonl); 130 interrupted (Ctrl-C, SIGTERM, SIGHUP: nothing is left "
             "behind)")


def _identity(path):
    """(device, inode) of an existing file (symlinks followed), else None."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


class Outputs:
    """The output paths of one run, checked against its inputs and against each other.

    Parameters
    ----------
    inputs : paths every output is compared with (after ``..`` and symlinks, and by inode)
    overwrite : bool
        Accept outputs that exist (``--overwrite``); inputs are refused all the same.
    """

    def __init__(self, inputs, overwrite=False):
        self.overwrite = bool(overwrite)
        self._inputs = [(Path(p), Path(os.path.realpath(p)), _identity(p))
                        for p in inputs if p is not None]
        self._claimed = {}

    def _check_not_input(self, path, real, flag):
        ident = _identity(path)
        for inp, inp_real, inp_ident in self._inputs:
            if real == inp_real or (ident is not None and ident == inp_ident):
                raise ValueError(f"{flag} {path}: is the input {inp}; expected another path "
                                 "(inputs are never written)")

    def claim(self, path, flag, folder_made_later=False, sweep=True):
        """``path`` as a Path once it passes every rule, else ValueError naming ``flag``.
        Stale temporary files of killed runs beside it are removed (when ``sweep``)."""
        path = as_output_path(path, flag)
        real = Path(os.path.realpath(path))
        self._check_not_input(path, real, flag)
        other = self._claimed.get(real)
        if other is not None:
            raise ValueError(f"{flag} {path}: is also the output of {other[0]} ({other[1]}); "
                             "expected a path of its own")
        if os.path.lexists(path) and not self.overwrite:
            raise ValueError(f"{flag} {path}: exists; expected a new path (or pass --overwrite "
                             "to replace it)")
        if not folder_made_later:
            if not path.parent.is_dir():
                raise ValueError(f"{flag} {path}: no such folder {path.parent}")
            if sweep:
                sweep_stale(path)
        self._claimed[real] = (flag, path)
        return path

    def claim_folder(self, folder, names, flag):
        """The paths ``folder/name`` for the files ``names`` (their base names), refused when
        two inputs share a name (one would replace the other) or any one breaks a rule."""
        folder = Path(folder)
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"{flag} {folder}: is a file; expected a folder")
        seen = {}
        for name in names:
            base = Path(name).name
            if base in seen:
                raise ValueError(f"{flag} {folder}: {seen[base]} and {name} would both be "
                                 f"written as {folder / base}; expected inputs of distinct "
                                 "names")
            seen[base] = name
        made_later = not folder.is_dir()
        if not made_later:
            sweep_stale_folder(folder)          # once for the folder, not once per name
        return [self.claim(folder / Path(n).name, flag, made_later, sweep=False)
                for n in names]


@contextmanager
def interruptible(signals=("SIGINT", "SIGTERM", "SIGHUP")):
    """Within: the first of ``signals`` raises KeyboardInterrupt (the library then removes
    what it was writing); a second one during that clean-up is held off, not raised, so the
    clean-up ends. On leaving, every temporary file still registered is removed."""
    state = {"signum": None}

    def handler(signum, frame):
        if state["signum"] is None:
            state["signum"] = signum
            raise KeyboardInterrupt
    previous = {}
    for name in signals:
        sig = getattr(signal, name, None)
        if sig is not None:
            try:
                previous[sig] = signal.signal(sig, handler)
            except ValueError:                   # not the main thread: leave them alone
                pass
    try:
        yield state
    finally:
        state["signum"] = state["signum"] or "leaving"     # no KeyboardInterrupt from here on
        remove_live_temps()
        for sig, old in previous.items():
            signal.signal(sig, old)


#: the library's names of arguments -> the CLI's flags (library messages name no flag)
_FLAGS = (("skip_corrupt=True", "--skip-corrupt"), ("overwrite=True", "--overwrite"),
          ("rescale_model=True", "--rescale-model"), ("rescale_model: ", "--rescale-model: "),
          ("codec: ", "--codec: "), ("codec=...", "--codec"), ("pix_fmt: ", "--pix-fmt: "),
          ("bitrate: ", "--bitrate: "),
          ("chroma_siting: ", "--chroma-siting: "), ("interpolation: ", "--interpolation: "),
          ("fill: ", "--fill: "), ("alpha: ", "--alpha: "), ("board: ", "--board: "))


def translate(message):
    """A library message in the CLI's words: argument names become the flags that set them."""
    import re
    text = str(message)
    for name, flag in _FLAGS:
        text = text.replace(name, flag)
    return re.sub(r"\boutput='(same|fit|crop)'", r"--framing \1", text)
