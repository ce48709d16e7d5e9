"""Named suites of rendered cases with a known lens (scene kind, lens, size, seed), shared by
``bench/bench_autofit.py`` and the tests, and the line-less images a fit must refuse.

>>> case = suite("tests")[0]
>>> image, model = case.render(), case.model            # uint8 (h, w), RadialModel
"""
from dataclasses import dataclass

import numpy as np

from .._optional import require
from ..evaluate import frame_radius
from ..models.radial import RadialModel
from . import scenes
from .synth import render_scene, sensor

#: the frame size of the suites (modest: a fit takes about a second)
SIZE = (640, 480)
#: issue 9's targets on rendered cases: lr_error, centre error (px), and how far a curved
#: distractor may move the model (corner_displacement_error against the fit without it, px)
TARGET_LR, TARGET_CENTER, TARGET_MOVE = 0.01, 5.0, 0.5


def lens(kind, strength, size=SIZE, offset=(0.0, 0.0), strength4=0.0):
    """A RadialModel of normalised strength s = k_2 r_max^2 (and s4 = k_4 r_max^4), its centre
    ``offset`` px from the image centre, r_max the distance from that centre to the farthest
    frame corner: L(r) = 1 + s (r / r_max)^2 + s4 (r / r_max)^4.

    Polynomial kind (undistorted = c + L (x - c)): s > 0 corrects barrel distortion, s < 0
    pincushion; division kind (c + (x - c) / L): s < 0 corrects barrel."""
    w, h = size
    c = np.array([(w - 1) / 2.0 + offset[0], (h - 1) / 2.0 + offset[1]])
    rm = frame_radius(c, size)
    return RadialModel(c, [1.0, 0.0, strength / rm ** 2, 0.0, strength4 / rm ** 4], kind=kind,
                       image_size=size)


@dataclass(frozen=True)
class Case:
    """One rendered scene seen through a known lens.

    Attributes
    ----------
    scene : str
        A key of :data:`gpudist.lines.scenes.SCENES`, optionally ``"+distractor"`` (a key of
        :data:`~gpudist.lines.scenes.DISTRACTORS`), e.g. ``"tiles+foliage"``.
    kind, strength, offset, strength4
        The lens (see :func:`lens`).
    size : (w, h)
    seed : int
        Scene randomness and sensor noise.
    noise, blur : float
        Sensor noise (grey levels) and optical blur (px) of :func:`~gpudist.lines.synth.sensor`.
    options : tuple of (name, value)
        Scene options (e.g. ``(("center_lines", False),)`` for a facade without the two lines
        through the centre).
    """
    scene: str
    kind: str
    strength: float
    offset: tuple = (0.0, 0.0)
    size: tuple = SIZE
    seed: int = 0
    noise: float = 2.0
    blur: float = 0.0
    strength4: float = 0.0
    options: tuple = ()

    @property
    def name(self):
        extra = "".join(f",{k}={v}" for k, v in self.options)
        size = "" if tuple(self.size) == SIZE else f" {self.size[0]}x{self.size[1]}"
        return (f"{self.scene}{extra} {self.kind[:3]} s={self.strength:+.2f}"
                f"{f' s4={self.strength4:+.2f}' if self.strength4 else ''} "
                f"c{self.offset[0]:+.0f}{self.offset[1]:+.0f}{size}")

    @property
    def model(self):
        return lens(self.kind, self.strength, self.size, self.offset, self.strength4)

    @property
    def base(self):
        """The same case without its distractor (itself when it has none)."""
        return Case(**{**self.__dict__, "scene": self.scene.split("+")[0]})

    def scene_function(self):
        """(points, extent) -> grey levels of this case's scene."""
        name, _, distractor = self.scene.partition("+")
        if name not in scenes.SCENES:
            raise ValueError(f"scene: expected one of {sorted(scenes.SCENES)}, got {name!r}")
        base = scenes.SCENES[name]
        opts = dict(self.options)
        if opts.pop("center_lines", True) and name == "windows":
            opts["center_lines"] = tuple(self.model.center)
        if distractor:
            return lambda p, e: scenes.with_distractor(p, e, base, distractor, self.seed, **opts)
        return lambda p, e: base(p, e, seed=self.seed, **opts)

    def render(self, supersample=3):
        """The case's image: (h, w) uint8."""
        img = render_scene(self.model, self.size, supersample=supersample,
                           scene=self.scene_function(), adaptive=True)
        return sensor(img, self.noise, self.blur, self.seed)


# lenses from weak to strong, both kinds; centres up to 40 px off the image centre
LENSES = (("polynomial", 0.05), ("polynomial", 0.15), ("polynomial", -0.15),
          ("polynomial", 0.30), ("polynomial", -0.25), ("division", -0.05),
          ("division", -0.15), ("division", -0.25), ("division", -0.35))
OFFSETS = ((0.0, 0.0), (12.0, -8.0), (-25.0, 15.0), (40.0, 0.0), (-20.0, -34.0))


def _cases(scene, picks, seed, **kw):
    return [Case(scene, *LENSES[i], offset=OFFSETS[(i + seed) % len(OFFSETS)], seed=seed, **kw)
            for i in picks]


def _bench():
    out = (_cases("windows", (0, 1, 2, 5, 8), 1)
           + _cases("windows", (3, 6, 7), 2, options=(("center_lines", False),))
           + _cases("tiles", (0, 2, 4, 6, 8), 3)
           + _cases("grid", (1, 3, 5, 7), 4, blur=0.8, noise=3.0))
    # each distractor case is a base case above with something curved painted over it
    pairs = (("windows+arches", 1), ("windows+circles", 8), ("tiles+foliage", 6),
             ("tiles+text", 2), ("grid+waves", 3))
    by_scene = {}
    for c in out:
        by_scene.setdefault((c.scene, c.options, LENSES.index((c.kind, c.strength))), c)
    for scene, lens_index in pairs:
        base = by_scene[(scene.split("+")[0], (), lens_index)]
        out.append(Case(**{**base.__dict__, "scene": scene}))
    return out


def _tests():
    return [Case("windows", "polynomial", 0.15, (12.0, -8.0), seed=1),
            Case("tiles", "division", -0.25, (-25.0, 15.0), seed=3),
            Case("windows", "division", -0.25, (-20.0, -34.0), seed=2,
                 options=(("center_lines", False),)),
            Case("grid", "polynomial", -0.15, (40.0, 0.0), seed=4, blur=0.8, noise=3.0),
            Case("tiles+foliage", "division", -0.25, (-25.0, 15.0), seed=3),
            Case("windows", "division", -0.35, (-20.0, -34.0), seed=1),
            Case("windows+circles", "division", -0.35, (-20.0, -34.0), seed=1)]


SUITES = {"bench": _bench, "tests": _tests}


def suite(name="bench"):
    """The named suite's cases (a list of :class:`Case`): ``"bench"`` (every scene kind, every
    lens of :data:`LENSES`, distractor cases paired with their base case) or ``"tests"`` (one
    case per scene kind, the facade with and without its two lines through the centre, two
    distractor cases with their base: foliage, and the circles that moved the model most)."""
    if name not in SUITES:
        raise ValueError(f"suite: expected one of {sorted(SUITES)}, got {name!r}")
    return SUITES[name]()


# -- images without straight lines: a fit must say it cannot tell -------------------------------
def noise_image():
    """Uniform grey noise, 320x240 uint8 (the issue's ``integers(0, 256, (240, 320))``)."""
    return np.random.default_rng(0).integers(0, 256, (240, 320)).astype(np.uint8)


def circles_image(size=SIZE, seed=0):
    """A wall of discs and rings (no lens: nothing straight to find), uint8."""
    w, h = size
    identity = RadialModel(((w - 1) / 2.0, (h - 1) / 2.0), [1.0])
    img = render_scene(identity, size, supersample=3, adaptive=True,
                       scene=lambda p, e: scenes.circle_wall(p, e, seed=seed))
    return sensor(img, 2.0, 0.0, seed)


def video_frame(path, index=150):
    """Frame ``index`` of a video as (h, w, 3) BGR uint8 (PyAV), e.g. the close-up of a bird,
    frame 150 of ``cockatoo.mp4``."""
    av = require("av", "reading videos")
    with av.open(str(path)) as container:
        for i, frame in enumerate(container.decode(video=0)):
            if i == index:
                return frame.to_ndarray(format="bgr24")
    raise ValueError(f"{path}: expected at least {index + 1} frames, got {i + 1}")


def lineless_images(cockatoo=None):
    """{name: image} of the line-less images: noise, circles and (when ``cockatoo``, the path
    of cockatoo.mp4, exists) the bird close-up."""
    out = {"noise 320x240": noise_image(), "circles 640x480": circles_image()}
    if cockatoo is not None and cockatoo.is_file():
        out["cockatoo frame 150"] = video_frame(cockatoo)
    return out
