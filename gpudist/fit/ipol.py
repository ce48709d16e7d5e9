"""IPOL 2016/130's own results on the example photos whose edge points are in
../shared/data/lines_ipol130 (for tests and benchmarks): the model its program printed for
the lines of each point file, and the sizes of the photos.

The program (Santana-Cedres et al., "An iterative optimization algorithm for lens distortion
correction using two-parameter models", IPOL 2016, doi:10.5201/ipol.2016.130), run with its
example settings (Canny 0.8, normalised strength 0..3, 10 px, 10 degrees, division model,
centre optimised) found 43 lines / 4754 points on building, 23 / 2671 on rubiks and 72 / 6444
on chicago: exactly the lines of building_lines_b.txt, rubiks_lines.txt and chicago_lines.txt.
Its models (``results.json`` of hugohadfield/LensDistortionFromLines, output/*/, the
program's outputs kept by that fork) are division models L(r) = 1 + k2 r^2 + k4 r^4 about a
centre given, like the points of the files, with y counting up from the bottom row (the
point files and these centres are in one frame: no flip is needed to compare them; see
:func:`gpudist.evaluate.ipol_lines_in_image` for image coordinates).
"""
from ..models.radial import RadialModel

#: (w, h) of the photo each point file comes from
SIZES = {"building_lines_a.txt": (1072, 712), "building_lines_b.txt": (1072, 712),
         "rubiks_lines.txt": (800, 600), "chicago_lines.txt": (2000, 1500)}

#: point file -> (centre (x, y), k2, k4) of the program's division model for its lines
PUBLISHED = {
    "building_lines_b.txt": ((531.0090598690366, 361.9780079186844), -1.5529712591459686e-06,
                             -1.0783625887324744e-12),
    "rubiks_lines.txt": ((420.6673650644664, 342.4078469612204), -1.7416020481992757e-06,
                         -5.605012272338025e-12),
    "chicago_lines.txt": ((1000.0, 750.0), -3.490909153961937e-07, 0.0),
}


def published_model(name):
    """The program's model for point file ``name`` (a key of PUBLISHED) as a RadialModel."""
    center, k2, k4 = PUBLISHED[name]
    return RadialModel(center, [1.0, 0.0, k2, 0.0, k4], kind="division",
                       image_size=SIZES[name])
