"""What a media file holds, found by opening it once (PyAV): image or video, size, pixel
format, codec, frame count, rate, container and streams."""
from dataclasses import dataclass
from pathlib import Path

from .._optional import require


def _import_av():
    return require("av", "video undistortion")


@dataclass(frozen=True)
class MediaInfo:
    """What :func:`probe` found; also read as a dict (``info["size"]``)."""
    kind: str
    size: tuple
    pix_fmt: str
    codec: str
    frames: int
    rate: object
    format: str
    streams: list

    def __getitem__(self, key):
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)


def probe(path):
    """What ``path`` holds, by opening it (not by its extension).

    Returns
    -------
    MediaInfo (readable as a dict) with ``kind`` ("image" or "video"), ``size`` (w, h), ``pix_fmt``, ``codec``,
    ``frames`` (container's count, 0 when unknown), ``rate`` (Fraction or None), ``format``
    (container), ``streams`` (list of (index, type, codec)).

    Raises
    ------
    FileNotFoundError, or ValueError naming the file when it is no readable image or video.
    """
    av = _import_av()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        with av.open(str(path)) as c:
            if not c.streams.video:
                raise ValueError(f"{path}: expected an image or a video, found no video stream "
                                 f"(streams: {[s.type for s in c.streams]})")
            s = c.streams.video[0]
            cc = s.codec_context
            if cc.pix_fmt is None or not cc.width or not cc.height:
                raise ValueError(f"{path}: expected a video whose first frame can be read, got "
                                 f"a {cc.name} stream without a readable frame (the file is "
                                 "truncated or corrupt)")
            fmt = c.format.name
            image = fmt == "image2" or fmt.endswith("_pipe") or (fmt == "webp") or (
                cc.name in ("png", "mjpeg", "bmp", "tiff", "webp") and (s.frames or 0) <= 1
                and s.duration is None and fmt not in ("mov,mp4,m4a,3gp,3g2,mj2", "avi",
                                                       "matroska,webm"))
            return MediaInfo("image" if image else "video", (cc.width, cc.height), cc.pix_fmt,
                             cc.name, int(s.frames or 0), s.average_rate or s.guessed_rate,
                             fmt, [(t.index, t.type, t.codec_context.name if t.codec_context
                                    else None) for t in c.streams])
    except av.error.FFmpegError as exc:
        raise ValueError(f"{path}: not a readable image or video ({exc})") from None

