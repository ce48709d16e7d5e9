"""The batch's progress bar: files done (of all), with the frames written so far (finished
files and those in flight), safe to update from the thread that receives worker events."""
import threading
import time

from .._optional import require


class Progress:
    """A tqdm bar over ``total`` files (none when ``enabled`` is False)."""

    def __init__(self, total, enabled):
        self._lock = threading.Lock()
        self._done_frames = 0
        self._in_flight = {}
        self._bar = None
        self._shown = 0.0
        if enabled:
            tqdm = require("tqdm", "the progress bar")
            self._bar = tqdm.tqdm(total=total, unit="file", dynamic_ncols=True)

    def _show(self, force=False):
        """The frame count, redrawn at most five times a second (unless ``force``)."""
        frames = self._done_frames + sum(self._in_flight.values())
        self._bar.set_postfix_str(f"{frames} frames", refresh=False)
        now = time.monotonic()
        if force or now - self._shown >= 0.2:
            self._shown = now
            self._bar.refresh()

    def frames(self, label, done):
        """The file ``label`` in flight has ``done`` frames (of its current attempt)."""
        if self._bar is None:
            return
        with self._lock:
            self._in_flight[label] = done
            self._show()

    def finished(self, label, frames):
        """The file ``label`` ended (``frames`` written; 0 when skipped or failed)."""
        if self._bar is None:
            return
        with self._lock:
            self._in_flight.pop(label, None)
            self._done_frames += frames
            self._show()
            self._bar.update(1)

    def write(self, text):
        """Print ``text`` above the bar."""
        if self._bar is None:
            print(text)
            return
        with self._lock:
            self._bar.write(text)

    def close(self):
        if self._bar is not None:
            self._bar.close()
