"""The automatic fit judged against the truth (issue 9's targets): every scene kind of the
"tests" suite recovered (L(r) within 1 % over the frame, centre within 5 px), line-less images
never determined (and the CLI's exit status 3), a curved distractor moving the model by less
than TARGET_MOVE."""
import numpy as np
import pytest

import gpudist
from gpudist.cli import main
from gpudist.evaluate import center_error, corner_displacement_error, lr_error
from gpudist.imageio import write_image
from gpudist.lines.suite import (TARGET_CENTER, TARGET_LR, TARGET_MOVE, circles_image,
                                 noise_image, suite, video_frame)

CASES = {c.name: c for c in suite("tests")}


def fit(image, kind="polynomial"):
    return gpudist.fit_image(image, kind=kind, optimize_center=True)


def determined(image):
    """The fit's verdict on ``image``: ImageFit's ``determined`` if it has one, else its
    FitResult's; a ValueError (too few lines) is a refusal: False."""
    try:
        res = fit(image)
    except ValueError:
        return False
    value = getattr(res, "determined", None)
    return bool(res.fit.determined if value is None else value)


@pytest.fixture(scope="module")
def fits():
    """Fits of the suite's cases, made once."""
    cache = {}

    def get(name):
        if name not in cache:
            case = CASES[name]
            cache[name] = fit(case.render(), case.kind)
        return cache[name]
    return get


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_scene_recovered(fits, name):
    case = CASES[name]
    res = fits(name)
    assert lr_error(res.model, case.model, case.size) < TARGET_LR
    assert center_error(res.model, case.model) < TARGET_CENTER


@pytest.mark.slow
def test_a_curved_distractor_does_not_move_the_model(fits):
    pairs = [(n, c.base.name) for n, c in CASES.items() if "+" in c.scene]
    assert pairs
    for with_it, without in pairs:
        size = CASES[with_it].size
        moved = corner_displacement_error(fits(with_it).model, fits(without).model, size)
        assert moved < TARGET_MOVE, (with_it, moved)


@pytest.mark.slow
@pytest.mark.parametrize("make", [noise_image, lambda: circles_image((640, 480))],
                         ids=["noise", "circles"])
def test_lineless_image_is_not_determined(make):
    assert determined(make()) is False


@pytest.mark.slow
def test_bird_close_up_is_not_determined(shared_data):
    assert determined(video_frame(shared_data / "video" / "cockatoo.mp4", 150)) is False


@pytest.mark.slow
def test_cli_exit_status_3_on_a_lineless_image(tmp_path):
    path = write_image(tmp_path / "noise.png", noise_image())
    rc = main(["fit", str(path), "-o", str(tmp_path / "m.json")])
    assert rc == 3


def test_suite_cases_have_the_kinds_the_truth_tests_need():
    scenes = {c.scene for c in CASES.values()}
    assert {"windows", "tiles", "grid"} <= scenes and any("+" in s for s in scenes)
    assert all(c.base.name in CASES for c in CASES.values())
    assert np.all([c.size == (640, 480) for c in CASES.values()])


def test_reported_straightness_is_unchanged_by_the_zoom():
    """The fit's RMS straightness is measured at unit zoom: the same with and without the
    zoom (today rms_after is measured in the zoomed image)."""
    from gpudist.fit.synthetic import synthetic_lines
    true = suite("tests")[0].model
    lines = synthetic_lines(true, true.image_size, 12, 80, noise=0.5, seed=3)
    zoomed = gpudist.fit_lines(lines, image_size=true.image_size, zoom=True)
    plain = gpudist.fit_lines(lines, image_size=true.image_size, zoom=False)
    assert zoomed.zoom != pytest.approx(1.0, abs=1e-3)
    assert zoomed.rms_after == pytest.approx(plain.rms_after, rel=1e-6)
