"""The encoder of a video job: which codec (the input's family, what the container holds),
which pixel format, its x264-style options and bit rate, its time base, its warnings."""
from fractions import Fraction
from pathlib import Path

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
