"""The batch's manifest (``manifest.jsonl`` in the output folder): one JSON row per input,
appended as each file ends (a killed run keeps what it finished), rewritten at the end with the
latest row per input. A row of a finished output vouches for it on the next run (resume)."""
import hashlib
import json
import os
from pathlib import Path

from .._atomic import write_text

#: the fields every row has (more follow: worker, bytes, mtime_ns, settings)
FIELDS = ("input", "output", "status", "kind", "frames", "seconds", "error")
#: statuses of a row: the output written by this run, vouched for by an earlier row, or none
DONE, SKIPPED, FAILED = "done", "skipped", "failed"
#: options that do not change what is written
_NEUTRAL = ("device", "callback", "progress")


def settings_key(model, options):
    """A digest of the model and the options that shape the output: an earlier row vouches
    for an output only when it was made with the same."""
    desc = model.to_dict() if hasattr(model, "to_dict") else repr(model)
    shaping = {k: v for k, v in sorted(options.items()) if k not in _NEUTRAL}
    text = json.dumps([type(model).__name__, desc, shaping], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def make_row(src, dst, status, **fields):
    row = dict.fromkeys(FIELDS)
    row.update(input=str(src), output=str(dst), status=status, frames=0, seconds=0.0)
    row.update(fields)
    return row


def stamp(row, dst):
    """``row`` with the size and modification time of the output it wrote."""
    st = os.stat(dst)
    row.update(bytes=st.st_size, mtime_ns=st.st_mtime_ns)
    return row


class Manifest:
    """The rows of ``folder/manifest.jsonl``: those already there (latest per input; lines
    that do not parse, as a torn last line, are ignored) and this run's, appended as they
    come."""

    def __init__(self, path):
        self.path = Path(path)
        self.rows = {}
        try:
            text = self.path.read_text()
        except FileNotFoundError:
            text = ""
        self._torn = bool(text) and not text.endswith("\n")     # a killed writer's last line
        lines = text.splitlines()
        for line in lines:
            try:
                row = json.loads(line)
            except ValueError:
                continue
            if isinstance(row, dict) and isinstance(row.get("input"), str):
                self.rows[row["input"]] = row

    def vouches(self, src, dst, key):
        """The earlier row that shows ``dst`` complete (written for ``src`` with settings
        ``key``, still of the size and time it had), else None."""
        row = self.rows.get(str(src))
        if row is None or row.get("status") not in (DONE, SKIPPED):
            return None
        if row.get("output") != str(dst) or row.get("settings") != key:
            return None
        try:
            st = os.stat(dst)
        except OSError:
            return None
        if (st.st_size, st.st_mtime_ns) != (row.get("bytes"), row.get("mtime_ns")):
            return None
        return row

    def append(self, row):
        """Record ``row`` now (one line, flushed: a killed run keeps it)."""
        self.rows[row["input"]] = row
        with open(self.path, "a") as f:
            f.write("\n" * self._torn + json.dumps(row) + "\n")
            self._torn = False

    def compact(self, order=()):
        """Rewrite the file atomically with one row per input (the latest): the inputs of
        ``order`` first, in that order, then those of earlier runs."""
        first = [str(i) for i in order if str(i) in self.rows]
        taken = set(first)
        rest = [i for i in self.rows if i not in taken]
        write_text(self.path, "".join(json.dumps(self.rows[i]) + "\n" for i in first + rest))
