"""Partial chessboards: a board with marker dots seen only in part, found by the SB detector's
marker mode, placed on the board by its squares' colours and markers, refined by our fit and
calibrated on; a plain board seen in part is rejected with the reason."""
import json

import numpy as np
import pytest

from gpudist.calib.partial import front_facing, place_grid, square_labels
from gpudist.models.camera import CameraModel
from gpudist.models.rotations import rodrigues

PATTERN = (11, 8)
MARKERS = ((5, 4), (5, 5), (6, 5))


def _meta_of(pattern, markers, A, origin, shape):
    """The detector's labels of an (r, c) grid whose corner (x, y) is board corner
    A (x, y) + origin (what the detector reports for that view)."""
    labels = square_labels(pattern, markers)
    r, c = shape
    y, x = np.mgrid[0:r, 0:c]
    ij = np.einsum("ab,byx->ayx", A, np.stack([x, y])) + np.asarray(origin)[:, None, None]
    sq = ij + np.maximum(A @ np.array([1, 1]), 0)[:, None, None]
    return labels[sq[1], sq[0]], (ij[1] * pattern[0] + ij[0]).reshape(-1)


@pytest.mark.parametrize("A", [[[1, 0], [0, -1]], [[0, 1], [1, 0]], [[-1, 0], [0, -1]]])
def test_a_part_with_its_markers_has_one_place(A):
    A = np.array(A)
    origin = {(1, 0): (2, 6), (0, 1): (3, 2), (-1, 0): (9, 7)}[tuple(A[0])]
    meta, truth = _meta_of(PATTERN, MARKERS, A, origin, (4, 5))
    assert {3, 4} <= set(meta.ravel())                       # the markers are in the part
    # the grid's pixels: the board seen from its printed side, turned and tilted
    ij = np.column_stack([truth % PATTERN[0], truth // PATTERN[0]]).astype(float)
    pts = ij @ np.array([[30.0, -8.0], [5.0, 26.0]]).T + [100.0, 80.0]
    found = place_grid(meta, PATTERN, MARKERS)
    assert len(found) == 2              # the L of three markers is symmetric in a mirror...
    found = front_facing(found, pts, PATTERN[0])
    assert len(found) == 1 and np.array_equal(found[0], truth)     # ...the view is not
    # the same part of a plain board fits several places: it cannot be indexed
    plain, _ = _meta_of(PATTERN, (), A, origin, (4, 5))
    assert len(place_grid(plain, PATTERN)) > 1
    # the wrong markers: no place at all
    assert place_grid(meta, PATTERN, ((1, 1), (1, 2), (2, 2))) == []


def _partial_views(n_views, seed=3):
    """Renders of the 11x8 board with markers, so close that parts of it leave the frame."""
    from gpudist.calib.render import render_chessboard
    cam = CameraModel([[560, 0, 319.5], [0, 560, 239.5], [0, 0, 1]], (-0.15, 0.03),
                      (640, 480))
    rng = np.random.default_rng(seed)
    views = []
    for k in range(n_views):
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        rvec = axis / np.linalg.norm(axis) * np.deg2rad(rng.uniform(10, 35))
        depth = rng.uniform(5.5, 9.0)
        centre = np.array([5.0, 4.0, 0.0]) + np.r_[rng.uniform(-1.5, 1.5, 2), 0]
        t = np.r_[rng.uniform(-0.3, 0.3, 2) * depth, depth] - rodrigues(rvec) @ centre
        views.append(render_chessboard(cam, rvec, t, PATTERN, markers=MARKERS, seed=k))
    return cam, views


@pytest.mark.slow
def test_partial_views_calibrate_on_truth(tmp_path, capsys):
    cv2 = pytest.importorskip("cv2")
    from gpudist.calib import detect_boards
    from gpudist.cli import main
    cam, views = _partial_views(5)
    det = detect_boards([v.image for v in views], PATTERN, markers=MARKERS)
    assert len(det.names) >= 4 and len(det.partial) >= 4
    for name, pts, ids in zip(det.names, det.corners, det.ids):
        truth = views[int(name.split()[-1])].corners[ids]
        # placed right (a corner off by one square would be tens of pixels away), and ours
        assert np.sqrt(np.mean(np.sum((pts - truth) ** 2, axis=1))) < 0.05
    for why in det.rejected.values():
        assert "marker" in why or "regular" in why
    # a plain board's parts are not used: every view rejected, saying why
    plain = detect_boards([v.image for v in views[:1]], PATTERN)
    assert plain.names == [] and all("cannot be placed" in w for w in plain.rejected.values())
    # the verb: --markers, the partial views in the printed report and in report.json
    paths = []
    for k, v in enumerate(views):
        paths.append(str(tmp_path / f"v{k}.png"))
        cv2.imwrite(paths[-1], v.image)
    out = tmp_path / "camera.json"
    rc = main(["calibrate", *paths, "--board", "11x8", "--markers", "5,4,5,5,6,5", "-o",
               str(out), "--report", str(tmp_path / "rep")])
    assert rc == 0
    text = capsys.readouterr().out
    assert "partial views" in text
    got = CameraModel.load(out)
    assert np.abs(got.K - cam.K).max() < 1.0 and abs(got.dist[0] - cam.dist[0]) < 0.01
    data = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert len(data["partial_views"]) == len(det.partial)
    assert set(data["rejected_views"]) == {paths[int(n.split()[-1])] for n in det.rejected}


def test_a_real_plain_board_seen_in_part_is_rejected_with_the_reason(shared_data):
    cv2 = pytest.importorskip("cv2")
    from gpudist.calib import detect_boards
    img = cv2.imread(str(shared_data / "chessboard_opencv" / "left01.jpg"), 0)
    whole = detect_boards([img], (9, 6))
    assert whole.names == ["image 0"] and whole.partial == {}
    part = img.copy()
    part[:, 400:] = 200                                  # the board's right end painted out
    det = detect_boards([part], (9, 6))
    assert det.names == []
    assert "of its corners are in view" in det.rejected["image 0"]
    assert "cannot be placed" in det.rejected["image 0"]
