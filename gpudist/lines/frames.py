"""Frames spread over a video clip, decoded with PyAV, for self-calibration from footage."""
from pathlib import Path

import numpy as np

from .._optional import require
from ..errors import CorruptVideoError

VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".ts",
                  ".wmv", ".flv", ".3gp")


def is_video(path):
    """True when ``path``'s extension is that of a video container."""
    return Path(path).suffix.lower() in VIDEO_SUFFIXES


def sample_frames(path, n, total=None):
    """``n`` frames spread evenly over the clip (first to last), as (h, w, 3) BGR uint8.

    Parameters
    ----------
    path : str or Path
    n : int >= 1
    total : int or None
        The clip's frame count when the caller has probed it
        (:func:`gpudist.video.probe.probe`); None or 0: the container's, else counted by
        decoding once.

    Returns
    -------
    list of arrays (fewer than ``n`` when the clip is shorter), and the indices taken.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"frames: expected a positive integer, got {n!r}")
    av = require("av", "reading videos")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such video")
    if not total:
        total = _count(av, path)
    frames, taken, decoded = _pick(av, path, total, n)
    if len(frames) < min(n, total) and decoded < total:
        # the header over-counts (a damaged or oddly muxed clip): pick again from what decodes
        frames, taken, _ = _pick(av, path, decoded, n)
    if not frames:
        raise ValueError(f"{path}: could not decode any frame")
    return frames, taken


def _count(av, path):
    """The clip's frame count: the container's, else counted by decoding once."""
    try:
        container = av.open(str(path))
    except av.error.FFmpegError as exc:
        raise ValueError(f"{path}: not a readable video ({exc})") from None
    with container:
        if not container.streams.video:
            raise ValueError(f"{path}: expected a video stream, found none")
        stream = container.streams.video[0]
        total = int(stream.frames or 0)
        if total <= 0:                      # the container does not say: count once
            total = 0
            for _ in _decoded(av, path, container, stream):
                total += 1
    if total <= 0:
        raise ValueError(f"{path}: the video holds no frames")
    return total


def _pick(av, path, total, n):
    """One decoding pass keeping the frames at n indices spread over [0, total - 1]; returns
    them, their indices and the number of frames decoded."""
    wanted = np.unique(np.linspace(0, total - 1, min(n, total)).round().astype(int))
    pick = set(wanted.tolist())
    frames, taken, decoded = [], [], 0
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        for i, frame in enumerate(_decoded(av, path, container, stream)):
            decoded = i + 1
            if i in pick:
                frames.append(frame.to_ndarray(format="bgr24"))
                taken.append(i)
            if i >= wanted[-1]:
                break
    return frames, taken, decoded


def _decoded(av, path, container, stream):
    """The decoded frames of ``stream``; a frame that fails to decode raises
    :class:`~gpudist.video.CorruptVideoError` naming the file and the frame (none is skipped
    silently)."""
    frames = container.decode(stream)
    i = 0
    while True:
        try:
            frame = next(frames)
        except StopIteration:
            return
        except av.error.FFmpegError as exc:
            raise CorruptVideoError(f"{path}: frame {i} could not be decoded ({exc})") from None
        yield frame
        i += 1
