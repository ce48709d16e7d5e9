"""Hostile input to the library's entry points: degenerate or inconsistent input is a
ValueError/TypeError naming the argument or file (never a confident wrong result, never a
raw traceback from numpy, json or OpenCV), and the library's messages name no CLI flag."""
import numpy as np
import pytest

from gpudist import RadialModel, Undistorter
from gpudist.fit import fit_lines, read_lines


# -- model JSON -------------------------------------------------------------------------------
@pytest.mark.parametrize("text, match", [
    ('{"type": ["RadialModel"], "center": [1, 1], "coeffs": [1]}', "got type 'list'"),
    ('{"type": "RadialModel", "center": [1, 1], "coeffs": [' + "9" * 400 + "]}",
     "too large"),
    ('{"type": "RadialModel", "center": [1, 1], "coeffs": [' + "9" * 5000 + "]}",
     "ordinary numbers"),
    ("[" * 100000 + "]" * 100000, "nested too deeply"),
    ('{"type": "RadialModel", "center": [1, 1], "coeffs": [1e400]}', "finite"),
])
def test_model_file_hostile_content_is_a_value_error_naming_the_file(tmp_path, text, match):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as exc:
        RadialModel.load(path)
    assert "bad.json" in str(exc.value)


def test_none_and_empty_paths_are_type_and_value_errors(tmp_path):
    model = RadialModel((4, 4), [1, 0, 1e-3])
    with pytest.raises(TypeError, match="path: expected a file path .* got None"):
        RadialModel.load(None)
    with pytest.raises(TypeError, match="got None"):
        read_lines(None)
    with pytest.raises(ValueError, match="empty"):
        model.save("")
    with pytest.raises(FileNotFoundError, match="no such lines file"):
        read_lines(tmp_path / "none.txt")


# -- Undistorter ------------------------------------------------------------------------------
def test_undistorter_refuses_a_model_made_for_another_size():
    m = RadialModel((320, 240), [1, 0, 1e-7], image_size=(640, 480))
    with pytest.raises(ValueError, match=r"made for 640x480 images, got 320x240.*rescaled"):
        Undistorter(m, (320, 240))
    u = Undistorter(m.rescaled((320, 240)), (320, 240))
    assert u.size == (320, 240)


def test_undistorter_refuses_a_polynomial_float64_cannot_evaluate():
    m = RadialModel((88, 72), [1] + [1e-30] * 999)
    with pytest.raises(ValueError, match=r"degree 999\) overflows float64 at the frame's "
                                         r"radius"):
        Undistorter(m, (176, 144))
    Undistorter(RadialModel((88, 72), [1, 0, 1e-6, 0, 1e-12]), (176, 144))   # ordinary


@pytest.mark.parametrize("frames", [5, None, "frames", np.zeros((8, 8), np.uint8)])
def test_undistorter_frames_wants_an_iterable_of_frames(frames):
    u = Undistorter(RadialModel((8, 8), [1, 0, 1e-4]), (16, 16))
    with pytest.raises(TypeError, match="frames: expected an iterable of frames"):
        u.frames(frames)


# -- fit_lines --------------------------------------------------------------------------------
def test_fit_lines_refuses_points_outside_the_stated_frame(shared_data):
    lines = read_lines(shared_data / "lines_ipol130" / "building_lines_a.txt")
    with pytest.raises(ValueError, match=r"lines: expected points inside the 100x100 frame"):
        fit_lines(lines, image_size=(100, 100))
    with pytest.raises(ValueError, match="inside the 1072x712 frame.*scaled points"):
        fit_lines([p * 1e9 for p in lines], image_size=(1072, 712))


# -- calibrate --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def views(shared_data):
    pytest.importorskip("cv2")
    from gpudist import find_chessboard
    from gpudist.calib.targets import board_points
    from gpudist.imageio import read_image
    folder = shared_data / "chessboard_opencv"
    corners = [find_chessboard(read_image(folder / f"left0{i}.jpg", grey=True), (9, 6))
               for i in (1, 2, 3, 4)]
    return board_points((9, 6), 1.0), corners


def test_calibrate_refuses_degenerate_or_inconsistent_views(views):
    from gpudist import calibrate
    board, corners = views
    with pytest.raises(ValueError, match="view 0: expected points inside the 64x48 frame"):
        calibrate(board, corners, (64, 48))
    with pytest.raises(ValueError, match="inside the 640x480 frame"):
        calibrate(board, [c * 1e15 for c in corners], (640, 480))
    with pytest.raises(ValueError, match="at least 3 distinct views, got 1 among 3"):
        calibrate(board, [corners[0]] * 3, (640, 480))
    res = calibrate(board, corners, (640, 480))
    assert 450 < res.camera.fx < 650 and res.rms < 1


def test_calibrate_refuses_absurd_solutions():
    from gpudist.calib.checks import check_solution
    K = np.array([[8e17, 0, 320], [0, 8e17, 240], [0, 0, 1.0]])
    with pytest.raises(ValueError, match="focal lengths"):
        check_solution(K, 0.3, (640, 480))
    with pytest.raises(ValueError, match="rms reprojection error"):
        check_solution(np.array([[500, 0, 320], [0, 500, 240], [0, 0, 1.0]]), 3.3e14,
                       (640, 480))
    with pytest.raises(ValueError, match="finite"):
        check_solution(np.full((3, 3), np.nan), 1.0, (640, 480))


# -- find_chessboard --------------------------------------------------------------------------
def test_find_chessboard_small_pattern_and_image_are_value_errors():
    pytest.importorskip("cv2")
    from gpudist import find_chessboard
    with pytest.raises(ValueError, match="at least 3x3 inner corners for the detectors, got 2x2"):
        find_chessboard(np.zeros((480, 640), np.uint8), (2, 2))
    with pytest.raises(ValueError, match="at least 16x16 px, got shape"):
        find_chessboard(np.zeros((8, 8), np.uint8), (9, 6))


# -- messages ---------------------------------------------------------------------------------
def test_library_messages_name_arguments_the_cli_translates_them():
    from gpudist.cli_rules import translate
    from gpudist.files import check_model_size, check_paths
    m = RadialModel((4, 4), [1, 0, 1e-3], image_size=(8, 8))
    with pytest.raises(ValueError) as exc:
        check_model_size(m, (16, 16), False, "in.mp4")
    assert "--" not in str(exc.value) and "rescale_model=True" in str(exc.value)
    assert "--rescale-model" in translate(exc.value)
    with pytest.raises(ValueError) as exc:
        check_paths(__file__, __file__, overwrite=True)
    assert "--" not in str(exc.value)
    assert translate("output='crop': no rectangle") == "--framing crop: no rectangle"
