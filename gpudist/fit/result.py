"""FitResult: the outcome of :func:`gpudist.fit.fit_lines`, its text report, and the result
of no fit."""
from dataclasses import dataclass

import numpy as np

from .._checks import as_size
from ..models.radial import RadialModel


#: the energies a FitResult reports (gpudist.fit.energy)
ENERGY_NAMES = ("algebraic", "distance", "point")


@dataclass(repr=False)
class FitResult:
    """The outcome of :func:`fit_lines`.

    Attributes
    ----------
    model : RadialModel
        The fitted model (pixels), zoomed when ``zoom`` was asked.
    kind, params, center, coeffs, zoom
        Its kind, the free powers, the centre (pixels), k_0..k_N, the zoom factor applied.
    determined : bool
        False when the lines do not determine the model (then ``model`` is the best one found,
        often the trivial L = 1) -- ``message`` says why.
    energies_before, energies_after : dict
        algebraic, distance, point energies (pixels^4, pixels^2, pixels^2) of the identity
        model and of ``model`` normalised to k_0 = 1.
    rms_before, rms_after : float
        RMS point-to-line distance in pixels of the input image, without correction and with
        ``model`` normalised to unit magnification at its centre (k_0 = 1: the IPOL
        articles' measure; a zoom does not change it); ``line_rms_before``/``line_rms_after``
        per line.
    corner_shift, corner_shift_std : float
        The largest displacement of a frame point under the correction (k_0 = 1: how far the
        corners move), pixels, and its standard error (the line-clustered covariance of the
        refinement carried through; inf when unknown).
    center_determined : bool
        With ``optimize_center``: False when the lines hold the centre only weakly -- the
        refinement ran into the ``center_bound`` box (the centre is then held at the start and
        the coefficients refitted there) or its standard error exceeds CENTER_STD_WEAK of the
        smaller image side; ``message`` says which. True for a fixed centre.
    center_std : (2,) float
        Standard error of the refined centre (pixels, from the Jacobian at the solution); NaN
        when the centre was not refined.
    rms_source : float or None
        The refinement's objective: RMS of the point-to-line distances divided by the local
        magnification of the correction, i.e. about the distances in the source image (pixels);
        None when no refinement ran or its model was refused. With the linear loss it lies
        within 0.05 % of the least-squares minimum (the polish, gpudist.fit.refine.polish).
    heldout_before, heldout_after, starts
        None from fit_lines; :func:`gpudist.fit_image` sets them (held-out straightness,
        source pixels, and the runs of its starts).
    algebraic_model : RadialModel or None
        The algebraic step's solution at the chosen centre (unzoomed).
    iterations : dict
        algebraic pair sweeps, centres tried, refinement function evaluations.
    timings : dict
        milliseconds per stage.
    """

    model: RadialModel
    kind: str
    params: tuple
    center: np.ndarray
    coeffs: np.ndarray
    zoom: float
    determined: bool
    message: str
    energies_before: dict
    energies_after: dict
    rms_before: float
    rms_after: float
    line_rms_before: np.ndarray
    line_rms_after: np.ndarray
    corner_shift: float
    corner_shift_std: float
    center_determined: bool
    center_std: np.ndarray
    rms_source: object
    loss: str
    algebraic_model: object
    iterations: dict
    timings: dict
    n_lines: int
    n_points: int
    optimize_center: bool
    #: set by :func:`gpudist.fit_image`: held-out straightness and the runs of its starts
    heldout_before: object = None
    heldout_after: object = None
    starts: object = None

    @classmethod
    def of(cls, lines, model, before, after, **fields):
        """The result for ``model`` on LineSet ``lines``: its centre and coefficients copied,
        the energies ``before`` and ``after`` (dicts of :meth:`LineMoments.energies`) split
        into the reported figures; ``fields`` the rest, by name."""
        return cls(model=model, center=model.center.copy(), coeffs=model.coeffs.copy(),
                   energies_before={k: before[k] for k in ENERGY_NAMES},
                   energies_after={k: after[k] for k in ENERGY_NAMES},
                   rms_before=before["rms"], rms_after=after["rms"],
                   line_rms_before=before["line_rms"], line_rms_after=after["line_rms"],
                   n_lines=len(lines), n_points=lines.n_points, **fields)

    def report(self):
        """Readable text summary."""
        m = self.model
        k = ", ".join(f"k{j}={c:.9g}" for j, c in enumerate(m.coeffs) if c != 0 or j == 0)
        lines = [
            f"lens distortion from {self.n_lines} lines, {self.n_points} points "
            f"({m.kind} model, params {self.params})",
            f"  status     : {'determined' if self.determined else 'UNDETERMINED'} "
            f"({self.message})",
            f"  centre     : ({m.center[0]:.4f}, {m.center[1]:.4f}) px" + (
                "" if not self.optimize_center else
                " (optimised, standard error " + ", ".join(f"{v:.3g}" for v in self.center_std)
                + " px" + ("" if self.center_determined else "; WEAKLY DETERMINED") + ")"),
            f"  model      : {k}",
            f"  zoom       : {self.zoom:.6g} (the figures below are taken at k0 = 1)",
            f"  corner shift: {self.corner_shift:.2f} +- {self.corner_shift_std:.2f} px "
            f"(how far the frame's corners move)",
            f"  RMS straightness: {self.rms_before:.4f} px before -> {self.rms_after:.4f} px "
            f"after, undistorted pixels (per line max {_largest(self.line_rms_after):.4f} px)",
        ]
        if self.rms_source is not None:
            lines.append(f"  RMS straightness in source pixels: {self.rms_source:.4f} px (the "
                         f"refinement's objective, {self.loss} loss)")
        for name in ENERGY_NAMES:
            lines.append(f"  E_{name:<9s}: {self.energies_before[name]:.6g} -> "
                         f"{self.energies_after[name]:.6g}")
        it = self.iterations
        lines.append(f"  iterations : {it['algebraic_sweeps']} algebraic sweep(s), "
                     f"{it['centres_tried']} centre(s) tried, {it['refine_nfev']} "
                     f"refinement evaluations")
        lines.append("  timings    : " + ", ".join(f"{k} {v:.1f} ms"
                                                   for k, v in self.timings.items()))
        return "\n".join(lines)

    def __repr__(self):
        return f"FitResult(model={self.model!r}, rms_after={self.rms_after:.4g})"


def undetermined_result(image_size, kind, message):
    """The FitResult of no fit: the identity model, undetermined, with ``message``."""
    size = as_size(image_size, "image_size")
    w, h = size
    model = RadialModel(((w - 1) / 2.0, (h - 1) / 2.0), [1.0], kind=kind, image_size=size)
    nan = float("nan")
    energies = {"algebraic": nan, "distance": nan, "point": nan}
    return FitResult(
        corner_shift=0.0, corner_shift_std=np.inf, center_determined=False,
        center_std=np.full(2, np.nan), rms_source=None, loss="linear", model=model, kind=kind,
        params=(), center=model.center.copy(), coeffs=model.coeffs.copy(), zoom=1.0,
        determined=False, message=message, energies_before=dict(energies),
        energies_after=dict(energies), rms_before=nan, rms_after=nan,
        line_rms_before=np.zeros(0), line_rms_after=np.zeros(0), algebraic_model=None,
        iterations={"algebraic_sweeps": 0, "centres_tried": 0, "refine_nfev": 0}, timings={},
        n_lines=0, n_points=0, optimize_center=False)


def _largest(values):
    """The largest of ``values``, NaN when there are none (np.max's initial=nan would give NaN
    always)."""
    values = np.asarray(values, dtype=np.float64)
    return float(values.max()) if values.size else float("nan")
