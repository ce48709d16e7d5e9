"""Property tests (hypothesis) of every parser of user input: model JSON, primitives (line)
files and the CLI's argument values raise nothing but their documented exceptions, and what
they accept round-trips."""
import contextlib
import io
import json
import math
import tempfile
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

from gpudist.models import RadialModel, load_model  # noqa: E402

SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
DOCUMENTED = (ValueError, TypeError, FileNotFoundError)

numbers = st.one_of(st.integers(min_value=-10**500, max_value=10**500),
                    st.floats(allow_nan=True, allow_infinity=True))
json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=12)),
    lambda children: st.one_of(st.lists(children, max_size=5),
                               st.dictionaries(st.text(max_size=8), children, max_size=5)),
    max_leaves=25)
model_like = st.fixed_dictionaries(
    {"type": st.sampled_from(["RadialModel", "CameraModel", "radial", ["RadialModel"], 3]),
     "center": st.one_of(st.lists(numbers, max_size=3), json_values),
     "coeffs": st.one_of(st.lists(numbers, max_size=6), json_values)},
    optional={"kind": st.one_of(st.sampled_from(["polynomial", "division"]), json_values),
              "image_size": st.one_of(st.lists(numbers, max_size=3), json_values),
              "K": json_values, "dist": json_values})


def _write(text, suffix):
    folder = Path(tempfile.mkdtemp())
    path = folder / f"f{suffix}"
    path.write_text(text) if isinstance(text, str) else path.write_bytes(text)
    return path


@SETTINGS
@given(st.one_of(model_like, json_values))
def test_model_json_raises_only_documented_errors(value):
    try:
        text = json.dumps(value)
    except (ValueError, OverflowError):
        return
    path = _write(text, ".json")
    try:
        model = load_model(path)
    except DOCUMENTED as exc:
        assert str(path.name) in str(exc)
        return
    again = _write("", ".json")
    again.unlink()
    model.save(again)
    assert load_model(again) == model


@SETTINGS
@given(st.binary(max_size=200))
def test_model_file_of_any_bytes_raises_only_documented_errors(data):
    try:
        RadialModel.load(_write(data, ".json"))
    except DOCUMENTED:
        pass


token = st.one_of(st.integers(min_value=-5, max_value=12).map(str),
                  st.floats(allow_nan=True, allow_infinity=True).map(repr),
                  st.sampled_from(["x", "1e999", "-0", "0x10", "١٢", "", "nan", "3.5.1"]))


@SETTINGS
@given(st.lists(token, max_size=40), st.sampled_from([" ", "\n", "\t", " \r\n"]))
def test_primitives_file_raises_only_documented_errors(tokens, sep):
    from gpudist.fit import read_lines, write_lines
    path = _write(sep.join(tokens), ".txt")
    try:
        lines = read_lines(path)
    except ValueError as exc:
        assert path.name in str(exc)
        return
    for arr in lines:
        assert arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] >= 3
        assert all(math.isfinite(v) for v in arr.ravel())
    if lines:
        out = path.with_name("again.txt")
        write_lines(out, lines)
        assert all((a == b).all() for a, b in zip(read_lines(out), lines))


@SETTINGS
@given(st.binary(max_size=300))
def test_primitives_file_of_any_bytes_raises_only_documented_errors(data):
    from gpudist.fit import read_lines
    try:
        read_lines(_write(data, ".txt"))
    except ValueError:
        pass


arg_text = st.one_of(st.text(max_size=12), st.floats().map(repr),
                     st.integers(min_value=-10**6, max_value=10**6).map(str),
                     st.sampled_from(["9x6", "0x0", "1e9x5", "nan", "inf", "-1", "4M", "1,2,3",
                                      "1,2", "255,0,0,255", "1072x712", "x", "99999x99999"]))
OPTIONS = [("undistort", "--fill"), ("undistort", "--crf"), ("undistort", "--framing"),
           ("undistort", "--interpolation"), ("fit", "--size"), ("fit", "--center"),
           ("fit", "--frames"), ("fit", "--params"), ("calibrate", "--square"),
           ("calibrate", "--alpha")]


@SETTINGS
@given(st.sampled_from(OPTIONS), st.lists(arg_text, min_size=1, max_size=2))
def test_cli_argument_values_parse_or_exit_2(option, values):
    from gpudist.cli import build_parser
    verb, flag = option
    base = {"undistort": ["in.mp4", "-m", "m.json", "-o", "o.mp4"],
            "fit": ["--lines", "L.txt", "-o", "m.json"],
            "calibrate": ["a.jpg", "--board", "9x6", "-o", "c.json"]}[verb]
    argv = [verb, *base, flag, *values]
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            args = build_parser().parse_args(argv)
    except SystemExit as exc:
        assert exc.code == 2
        return
    for name in ("square", "alpha", "center", "fill"):
        value = getattr(args, name, None)
        for v in (value if isinstance(value, (list, tuple)) else [value]):
            assert v is None or math.isfinite(v) or name == "fill"


@SETTINGS
@given(arg_text)
def test_board_and_bitrate_parse_or_value_error(text):
    from gpudist.calib import parse_board
    from gpudist.video.encoder import _parse_bitrate
    try:
        cols, rows = parse_board(text)
        assert 3 <= cols <= 1000 and 3 <= rows <= 1000
    except ValueError:
        pass
    try:
        assert _parse_bitrate(text) > 0
    except ValueError:
        pass
