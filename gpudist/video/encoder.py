"""The encoder of a video job: which codec (the input's family, what the container holds),
which pixel format, its x264-style options and bit rate, its time base, its warnings."""
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from .probe import _import_av

#: input codec -> encoders of the same family, first available wins
_FAMILY = {"h264": ("libx264",), "hevc": ("libx265", "libx264"), "mpeg4": ("mpeg4",),
           "vp9": ("libvpx-vp9",), "libvpx-vp9": ("libvpx-vp9",), "vp8": ("libvpx",),
           "libvpx": ("libvpx",), "av1": ("libsvtav1", "libaom-av1"),
           "libdav1d": ("libsvtav1", "libaom-av1"), "mjpeg": ("mjpeg",),
           "prores": ("prores_ks",), "ffv1": ("ffv1",), "rawvideo": ("rawvideo",),
           "png": ("png",), "cinepak": ("cinepak",), "mpeg2video": ("mpeg2video",),
           "mpeg1video": ("mpeg1video",), "huffyuv": ("huffyuv",), "utvideo": ("utvideo",),
           "h263": ("h263",), "msmpeg4v3": ("msmpeg4",), "dnxhd": ("dnxhd",)}
#: encoders that take preset / crf (x264 semantics), with our defaults
_CRF_CODECS = {"libx264": ("veryfast", 23), "libx264rgb": ("veryfast", 23),
               "libx265": ("veryfast", 28), "libvpx-vp9": (None, 32), "libsvtav1": (None, 35),
               "libaom-av1": (None, 35)}
#: stream metadata that would be stale after re-encoding
_STALE_TAGS = {"duration", "number_of_frames", "number_of_bytes", "encoder", "rotate",
               "bps", "_statistics_tags", "_statistics_writing_app",
               "_statistics_writing_date_utc"}

#: containers (by extension) that hold only some video codecs, and those they hold
_CONTAINER_CODECS = {
    ".mp4": {"h264", "hevc", "mpeg4", "av1", "vp9", "mpeg2video", "mpeg1video", "mjpeg"},
    ".m4v": {"h264", "hevc", "mpeg4"}, ".webm": {"vp8", "vp9", "av1"},
    ".mov": {"h264", "hevc", "mpeg4", "prores", "mjpeg", "png", "dnxhd", "rawvideo", "av1",
             "vp9", "mpeg2video"}}
#: encoders slower than ~real time on ordinary clips (warned about)
_SLOW_ENCODERS = {"libaom-av1": "libaom-av1 encodes at a few frames per second",
                  "cinepak": "FFmpeg's cinepak encoder runs at a few frames per second",
                  "libx265": None}
_SLOW_PRESETS = ("slower", "veryslow", "placebo")


def _pick_encoder(av, in_codec, codec, dst):
    if codec is not None:
        try:
            enc = av.codec.Codec(codec, "w")
        except Exception:  # noqa: BLE001 -- PyAV raises several kinds for unknown codecs
            raise ValueError(f"codec: expected a video encoder FFmpeg has (e.g. libx264, "
                             f"libx265, mpeg4, libvpx-vp9), got {codec!r}") from None
        if enc.type != "video":
            raise ValueError(f"codec: expected a video encoder (e.g. libx264, mpeg4), got "
                             f"{codec!r}, an {enc.type} encoder")
        accepted = _CONTAINER_CODECS.get(Path(dst).suffix.lower())
        if accepted is not None and enc.canonical_name not in accepted:
            raise ValueError(f"{dst}: a {Path(dst).suffix} file cannot hold {codec!r} "
                             f"({enc.canonical_name}); expected a codec it holds "
                             f"({', '.join(sorted(accepted))}) or another container (.mkv)")
        return codec
    accepted = _CONTAINER_CODECS.get(Path(dst).suffix.lower())
    for name in _FAMILY.get(in_codec, ()) + ("libx264", "mpeg4"):
        try:
            enc = av.codec.Codec(name, "w")
        except Exception:  # noqa: BLE001
            continue
        if accepted is None or enc.canonical_name in accepted:
            return name
    raise ValueError(f"{dst}: found no encoder for {in_codec}")


def _encoder_warnings(encoder, opts):
    """Why the chosen encoder will be slow, if it will."""
    out = []
    if _SLOW_ENCODERS.get(encoder):
        out.append(f"{_SLOW_ENCODERS[encoder]}; a faster choice: codec libx264")
    if opts.get("preset") in _SLOW_PRESETS:
        out.append(f"preset {opts['preset']!r} of {encoder} is very slow; 'veryfast' is "
                   "the default")
    return out


def _pick_pix_fmt(av, encoder, pix_fmt, in_fmt):
    formats = [f.name for f in (av.codec.Codec(encoder, "w").video_formats or ())]
    if pix_fmt is not None:
        if formats and pix_fmt not in formats:
            raise ValueError(f"pix_fmt: expected one of {', '.join(formats)} for {encoder}, "
                             f"got {pix_fmt!r}")
        return pix_fmt
    if not formats or in_fmt in formats:
        return in_fmt
    return "yuv420p" if "yuv420p" in formats else formats[0]


def _encoder_time_base(tb):
    """The input's time base, or the nearest one with a denominator <= 65535 (what the MPEG
    family of encoders accepts)."""
    tb = Fraction(tb)
    return tb if tb.denominator <= 65535 else tb.limit_denominator(65535)


def frame_rate(stream):
    """The frame rate of a video stream: its average, FFmpeg's guess, its base rate, or 25."""
    return Fraction(stream.average_rate or stream.guessed_rate or stream.base_rate or 25)


def _clean_tags(meta):
    return {k: v for k, v in dict(meta).items() if k.lower() not in _STALE_TAGS}



def _parse_bitrate(value):
    v = -1.0
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        v = float(value) if abs(value) < 1e18 else -1.0
    elif isinstance(value, str):
        s = value.strip().lower()
        mult = {"k": 1e3, "m": 1e6, "g": 1e9}.get(s[-1:], 1)
        try:
            v = float(s[:-1] if mult != 1 else s) * mult
        except ValueError:
            v = -1.0
    if 1 <= v < 1e18:                        # at least 1 bit/s, finite
        return int(v)
    raise ValueError(f"bitrate: expected a positive number of bits/s (e.g. 4000000 or '4M'), "
                     f"got {value!r}")


@dataclass(frozen=True)
class EncoderChoice:
    """What the output's video stream is encoded with: ``name`` (an FFmpeg encoder),
    ``pix_fmt``, AVOptions ``options`` (preset, crf, ...), ``bit_rate`` (bits/s or None) and
    ``warnings`` (why it will be slow)."""
    name: str
    pix_fmt: str
    options: dict
    bit_rate: object = None
    warnings: tuple = ()


def choose_encoder(av, in_codec, in_fmt, in_bit_rate, dst, *, codec=None, preset=None,
                   crf=None, bit_rate=None, pix_fmt=None, extra=None):
    """The :class:`EncoderChoice` for a video of codec ``in_codec`` and pixel format
    ``in_fmt`` written to ``dst``: ``codec`` or the input's family (one the container
    holds), ``pix_fmt`` or the input's when the encoder takes it, x264-style defaults
    (veryfast / crf 23 for libx264) unless ``bit_rate`` (parsed, bits/s) is given; ValueError
    naming what is refused."""
    encoder = _pick_encoder(av, in_codec, codec, dst)
    out_fmt = _pick_pix_fmt(av, encoder, pix_fmt, in_fmt)
    opts = {k: str(v) for k, v in (extra or {}).items()}
    defaults = _CRF_CODECS.get(encoder)
    if defaults is not None:
        if preset is not None or defaults[0] is not None:
            opts.setdefault("preset", str(preset if preset is not None else defaults[0]))
        if crf is not None or (bit_rate is None and defaults[1] is not None
                               and "qp" not in opts):
            opts.setdefault("crf", str(crf if crf is not None else defaults[1]))
    else:
        if preset is not None:
            opts["preset"] = str(preset)
        if crf is not None:
            opts["crf"] = str(crf)
    if bit_rate is None and defaults is None and in_bit_rate:
        bit_rate = int(in_bit_rate)
    return EncoderChoice(encoder, out_fmt, opts, bit_rate,
                         tuple(_encoder_warnings(encoder, opts)))


def open_encoder(stream, source, choice, size, threads, dst):
    """Configure and open the encoder of the output video ``stream`` (added to the output
    container) after ``choice``: frames of ``size`` (w, h), the input stream ``source``'s
    time base (nearest one MPEG encoders take), colour description and aspect ratio,
    ``threads`` encoder threads (0: FFmpeg's choice). Opened here, before any frame is
    decoded, so settings the encoder refuses (crf -5, a preset it lacks) end the run before
    any work; ValueError then."""
    av = _import_av()
    icc = source.codec_context
    stream.width, stream.height = size
    stream.pix_fmt = choice.pix_fmt
    enc_tb = _encoder_time_base(source.time_base or 1 / frame_rate(source))
    occ = stream.codec_context
    occ.time_base = stream.time_base = enc_tb
    # frame + slice threads (x264 then uses frame threads, as `ffmpeg -c:v libx264` does),
    # not PyAV's slice-only default
    occ.thread_type = "AUTO"
    occ.thread_count = int(threads)
    for attr in ("colorspace", "color_range", "color_primaries", "color_trc"):
        try:
            setattr(occ, attr, getattr(icc, attr))
        except (AttributeError, ValueError, TypeError):
            pass
    if icc.sample_aspect_ratio:
        occ.sample_aspect_ratio = icc.sample_aspect_ratio
    if choice.bit_rate is not None:
        occ.bit_rate = choice.bit_rate
    occ.options = dict(choice.options)
    try:
        occ.open()
    except av.error.FFmpegError as exc:
        raise ValueError(f"{dst}: {choice.name} refused the settings {choice.options} ({exc}); "
                         f"expected values it takes (e.g. libx264: crf 0..51, preset "
                         f"ultrafast..placebo)") from None
    stream.metadata.update(_clean_tags(source.metadata))
    return enc_tb
