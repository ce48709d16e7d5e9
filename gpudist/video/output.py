"""The output container of a video job: opened on a temporary file, the undistorted video
stream (its encoder opened by :func:`~gpudist.video.encoder.open_encoder`) and the input's
audio and subtitle streams copied, in the input's order, with tags that stay true."""
from dataclasses import dataclass, field

from .encoder import _clean_tags, frame_rate, open_encoder


@dataclass
class Output:
    """An open output: ``container``, the ``video`` stream and its encoder ``time_base``,
    ``copies`` (input stream index -> output stream), and labels of the streams ``copied``
    ("#1 audio aac") and ``dropped`` ("#2 data")."""
    container: object
    video: object
    time_base: object
    copies: dict = field(default_factory=dict)
    copied: list = field(default_factory=list)
    dropped: list = field(default_factory=list)

    def close(self):
        self.container.close()


def open_output(av, inp, tmp, dst, choice, size, threads):
    """Open ``tmp`` (the temporary file beside ``dst``, whose extension picks the container)
    for the undistorted copy of ``inp``; returns an :class:`Output`. ValueError naming
    ``dst`` when the container is unknown or cannot hold a stream; nothing is left open
    then."""
    try:
        container = av.open(str(tmp), "w")
    except ValueError as exc:
        raise ValueError(f"{dst}: cannot write this container ({exc}); expected an "
                         f"extension FFmpeg knows (.mp4, .mkv, .mov, .avi, .webm, ...), "
                         f"got {dst.suffix or 'none'!r}") from None
    try:
        return _add_streams(container, inp, dst, choice, size, threads)
    except BaseException:
        try:
            container.close()
        except Exception:  # noqa: BLE001 -- the original error matters
            pass
        raise


def _add_streams(container, inp, dst, choice, size, threads):
    container.metadata.update(_clean_tags(inp.metadata))
    vin = inp.streams.video[0]
    out = Output(container, None, None)
    for s in inp.streams:                  # in the input's order: #0 stays #0
        if s is vin:
            out.video = _video_stream(container, choice.name, frame_rate(vin), dst)
        elif s.type in ("audio", "subtitle"):
            try:
                o = container.add_stream_from_template(s)
            except Exception as exc:  # noqa: BLE001 -- a container that cannot hold it
                raise ValueError(f"{dst}: cannot carry {s.type} stream #{s.index} "
                                 f"({s.codec_context.name}) in this container ({exc}); "
                                 f"expected a container that can (e.g. "
                                 f"{'.mov' if dst.suffix.lower() == '.mkv' else '.mkv'})"
                                 ) from None
            o.metadata.update(_clean_tags(s.metadata))
            out.copies[s.index] = o
            out.copied.append(f"#{s.index} {s.type} {s.codec_context.name}")
        elif _rewritten_timecode(s, vin, container):
            out.copied.append(f"#{s.index} {s.type} timecode {s.metadata['timecode']} "
                              "(written again from the video's tag)")
        else:
            out.dropped.append(f"#{s.index} {s.type}")
    out.time_base = open_encoder(out.video, vin, choice, size, threads, dst)
    return out


def _video_stream(container, codec, rate, dst):
    """The output's video stream; ValueError naming ``dst`` when its container cannot hold
    ``codec`` (an audio or image container: .wav, .png)."""
    try:
        return container.add_stream(codec, rate=rate)
    except ValueError as exc:
        raise ValueError(f"{dst}: this container cannot hold {codec} video ({exc}); "
                         f"expected a container that can (.mp4, .mkv, .mov, ...) or a codec "
                         f"this one holds (codec=...), got {dst.suffix or 'no extension'!r}"
                         ) from None


#: muxers that write a timecode track (tmcd) from the video stream's "timecode" tag
_TIMECODE_MUXERS = ("mov", "mp4")


def _rewritten_timecode(s, vin, container):
    """Whether the data stream ``s`` is the input's timecode track, which the output's muxer
    writes again from the video's "timecode" tag (kept by open_encoder): not dropped."""
    tc = s.metadata.get("timecode")
    return (s.type == "data" and tc is not None and vin.metadata.get("timecode") == tc
            and container.format.name in _TIMECODE_MUXERS)
