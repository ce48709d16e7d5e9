"""Float64 twins of the line moments and straightness energies (kernels/moments.cl)."""
import numpy as np


def _line_cov_two_pass(feat, offsets):
    """Per-line covariance (L, F, F) of features ``feat`` (N, F): centred two-pass sums."""
    starts = np.asarray(offsets[:-1], dtype=np.int64)
    n = np.diff(offsets).astype(np.float64)
    mean = np.add.reduceat(feat, starts, axis=0) / n[:, None]
    dev = feat - np.repeat(mean, np.diff(offsets), axis=0)
    nf = feat.shape[1]
    cov = np.empty((n.size, nf, nf))
    for a in range(nf):
        for b in range(a, nf):
            cov[:, a, b] = cov[:, b, a] = np.add.reduceat(dev[:, a] * dev[:, b], starts) / n
    return cov


def corrected_points(points, model):
    """The model's corrected points relative to its centre, L(r) d (polynomial) or d / L(r)
    (division), d = x - c (N, 2)."""
    d = np.asarray(points, dtype=np.float64) - model.center
    lr = model.factor(np.hypot(d[:, 0], d[:, 1]))
    return d * lr[:, None] if model.kind == "polynomial" else d / lr[:, None]


def line_covariances(points, offsets, model):
    """Twin of line_moments FEATURE 0: per-line covariance (L, 2, 2) of corrected points."""
    return _line_cov_two_pass(corrected_points(points, model), offsets)


def basis_covariances(points, offsets, center, scale, exponents):
    """Twin of line_moments FEATURE 1: per-line covariance (L, 2 NB, 2 NB) of
    v = (r^e d_x ..., r^e d_y ...), d = (x - center) / scale."""
    d = (np.asarray(points, dtype=np.float64) - np.asarray(center, dtype=np.float64)) / scale
    r = np.hypot(d[:, 0], d[:, 1])
    rp = np.stack([r ** e for e in exponents], axis=1)
    feat = np.concatenate([rp * d[:, :1], rp * d[:, 1:]], axis=1)
    return _line_cov_two_pass(feat, offsets)


def line_energy(points, offsets, model, kind="algebraic"):
    """The straightness energies (gpudist.fit.energy) by eigvalsh of the two-pass
    covariances: algebraic (1/L) sum det S_l, distance (1/L) sum lambda_min, point
    sum N_l lambda_min / N."""
    cov = line_covariances(points, offsets, model)
    ev = np.linalg.eigvalsh(cov)
    lo = np.maximum(ev[:, 0], 0.0)
    if kind == "algebraic":
        return float(np.mean(ev[:, 0] * ev[:, 1]))
    if kind == "distance":
        return float(np.mean(lo))
    n = np.diff(offsets).astype(np.float64)
    return float(np.sum(n * lo) / n.sum())
