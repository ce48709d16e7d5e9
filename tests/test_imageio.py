"""Image I/O: the built-in PNG writer against OpenCV's decoder, atomic writes, clear errors
(unknown extension, channels, missing folder, float data)."""
import numpy as np
import pytest

from gpudist.imageio import _png_bytes, read_image, write_image

cv2 = pytest.importorskip("cv2")


@pytest.mark.parametrize("shape, dtype", [((7, 5), np.uint8), ((6, 4, 3), np.uint8),
                                          ((3, 9, 4), np.uint8), ((5, 5), np.uint16)])
def test_builtin_png_decodes_identically(shape, dtype, rng, tmp_path):
    img = rng.integers(0, np.iinfo(dtype).max, shape, dtype=dtype)
    path = tmp_path / "a.png"
    path.write_bytes(_png_bytes(img))
    back = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img.ndim == 3:   # OpenCV hands colour back as BGR(A)
        back = back[..., [2, 1, 0] + ([3] if shape[2] == 4 else [])]
    assert np.array_equal(back, img)


def test_write_read_round_trip_leaves_no_temporary(rng, tmp_path):
    img = rng.integers(0, 255, (10, 12, 3), dtype=np.uint8)
    write_image(tmp_path / "x.png", img)
    assert np.array_equal(read_image(tmp_path / "x.png"), img)
    assert [p.name for p in tmp_path.iterdir()] == ["x.png"]


def test_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such image"):
        read_image(tmp_path / "missing.png")
    (tmp_path / "bad.png").write_text("not an image")
    with pytest.raises(ValueError, match="not an image"):
        read_image(tmp_path / "bad.png")
    with pytest.raises(TypeError, match="uint8 or uint16"):
        _png_bytes(np.zeros((2, 2), np.float32))


@pytest.mark.parametrize("name", ["x.unknownext", "noextension"])
def test_write_refuses_an_unknown_extension(name, tmp_path):
    with pytest.raises(ValueError, match="extension|format"):
        write_image(tmp_path / name, np.zeros((4, 5, 3), np.uint8))


def test_write_refuses_two_channels(tmp_path):
    with pytest.raises(ValueError, match="channel"):
        write_image(tmp_path / "x.png", np.zeros((4, 5, 2), np.uint8))


def test_write_into_a_missing_folder_says_so(tmp_path):
    path = tmp_path / "nodir" / "x.png"
    with pytest.raises((FileNotFoundError, ValueError)) as info:
        write_image(path, np.zeros((4, 5, 3), np.uint8))
    said = str(info.value).replace(str(path), "PATH")
    assert any(w in said for w in ("folder", "director", "no such")), said


def test_float_image_is_refused_or_keeps_its_levels(tmp_path):
    img = np.linspace(0, 1, 20, dtype=np.float64).reshape(4, 5)
    try:
        write_image(tmp_path / "f.png", img)
    except (TypeError, ValueError):
        return                                   # refused: fine
    back = read_image(tmp_path / "f.png")
    assert back.dtype == np.uint8 and np.unique(back).size > 2, \
        f"float data written as {np.unique(back)} (OpenCV's CV_8U fallback, 0/1 bytes)"


@pytest.mark.parametrize("name", ["out.jpg", "out.bmp", "out.webp"])
def test_write_refuses_16_bit_samples_a_format_would_saturate(name, tmp_path):
    """OpenCV writes a uint16 image to an 8-bit format by saturating it (white where > 255):
    refused, nothing written; .png and .tif keep the 16 bits."""
    pytest.importorskip("cv2")
    img = np.full((8, 8, 3), 1000, np.uint16)
    with pytest.raises(ValueError, match="holds 8-bit samples"):
        write_image(tmp_path / name, img)
    assert list(tmp_path.iterdir()) == []
    for ok in ("out.png", "out.tif"):
        assert read_image(write_image(tmp_path / ok, img)).max() == 1000


def test_read_image_of_a_folder_says_so(tmp_path):
    """`gpudist fit DIR`: "is a folder", not "no such image file" (it exists)."""
    with pytest.raises(IsADirectoryError, match="is a folder"):
        read_image(tmp_path)
