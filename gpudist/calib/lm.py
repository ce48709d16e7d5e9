"""Levenberg-Marquardt for planar calibration on the normal equations, the per-view blocks
eliminated (Schur complement): each view's 6 pose parameters couple only to the few global
ones (intrinsics, distortion), so a step costs one (ng x ng) solve and V (6 x 6) inverses.
Host maths only.

Normal equations, per view i (points j of view i, Jacobian rows G_j global, E_j pose):
    U = sum G^T G,  W_i = sum_j G_j^T E_j,  V_i = sum_j E_j^T E_j,  g = sum G^T r,
    e_i = sum_j E_j^T r_j;
damped (Marquardt: diagonal scaled by 1 + lambda), reduced to the global block
    (U - sum W_i V_i^-1 W_i^T) dg = -(g - sum W_i V_i^-1 e_i),  dv_i = -V_i^-1 (e_i + W_i^T dg).
"""
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LMResult:
    """x : solution; fun : residuals at x (as ``normal`` returns them); nfev : residual
    evaluations; niter : accepted steps; converged : bool; normal : the normal equations at x
    (``normal(x)``'s tuple) when the last evaluation had them, else None."""

    x: np.ndarray
    fun: np.ndarray
    nfev: int
    niter: int
    converged: bool
    normal: tuple = None


def schur_solve(U, W, Vb, g, e, lam=0.0):
    """Solve the damped normal equations (J^T J + lam diag(J^T J)) d = -J^T r by eliminating
    the pose blocks; returns (d_global (ng,), d_pose (V, 6))."""
    ng, n_views = U.shape[0], W.shape[0]
    Ud = U + lam * np.diag(np.diag(U))
    Vd = Vb * (1.0 + lam * np.eye(6))                                # diagonal scaled
    Vinv = np.linalg.inv(Vd)                                        # (V, 6, 6)
    WVi = W @ Vinv                                                  # (V, ng, 6)
    Wf = W.transpose(1, 0, 2).reshape(ng, 6 * n_views)              # [W_1 .. W_V]
    WVf = WVi.transpose(1, 0, 2).reshape(ng, 6 * n_views)
    S = Ud - WVf @ Wf.T
    rhs = WVf @ e.reshape(-1) - g
    dg = np.linalg.solve(S, rhs) if ng else np.zeros(0)
    dv = -(Vinv @ (e + (dg @ Wf).reshape(n_views, 6))[..., None])[..., 0]
    return dg, dv


@dataclass(frozen=True)
class BlockInverse:
    """(J^T J)^-1 by blocks, global parameters first then 6 per view:
    [[S^-1, -S^-1 W V^-1], [., V^-1 + V^-1 W^T S^-1 W V^-1]], S the Schur complement.

    Sinv : (ng, ng); WV : (V, ng, 6) the W_i V_i^-1; Vinv : (V, 6, 6)
    """

    Sinv: np.ndarray
    WV: np.ndarray
    Vinv: np.ndarray

    def pose_blocks(self):
        """The (V, 6, 6) diagonal blocks of the poses, V_i^-1 + (W_i V_i^-1)^T S^-1 W_i V_i^-1."""
        return self.Vinv + self.WV.transpose(0, 2, 1) @ (self.Sinv @ self.WV)

    def dense(self):
        """The whole (ng + 6 V, ng + 6 V) matrix."""
        ng, n_views = self.Sinv.shape[0], self.WV.shape[0]
        WVf = self.WV.transpose(1, 0, 2).reshape(ng, 6 * n_views)
        n = ng + 6 * n_views
        out = np.empty((n, n))
        out[:ng, :ng] = self.Sinv
        cross = -self.Sinv @ WVf
        out[:ng, ng:] = cross
        out[ng:, :ng] = cross.T
        out[ng:, ng:] = WVf.T @ -cross
        idx = ng + 6 * np.arange(n_views)[:, None] + np.arange(6)       # (V, 6)
        out[idx[:, :, None], idx[:, None, :]] += self.Vinv
        return out


def schur_inverse_blocks(U, W, Vb):
    """:class:`BlockInverse` of J^T J from its blocks; the small inverses (V_i, S) are taken
    with their diagonals scaled to 1 (conditioning)."""
    ng = U.shape[0]
    dv = np.sqrt(np.maximum(np.einsum("vii->vi", Vb), 1e-300))      # (V, 6)
    Vinv = np.linalg.inv(Vb / dv[:, :, None] / dv[:, None, :]) / dv[:, :, None] / \
        dv[:, None, :]
    WV = W @ Vinv                                                    # W V^-1, (V, ng, 6)
    S = U - WV.transpose(1, 0, 2).reshape(ng, -1) @ W.transpose(1, 0, 2).reshape(ng, -1).T
    du = np.sqrt(np.maximum(np.diag(S), 1e-300))
    Sinv = np.linalg.pinv(S / np.outer(du, du), rcond=1e-15, hermitian=True) / \
        np.outer(du, du)
    return BlockInverse(Sinv, WV, Vinv)


def schur_inverse(U, W, Vb):
    """(J^T J)^-1 from its blocks (:func:`schur_inverse_blocks`), dense."""
    return schur_inverse_blocks(U, W, Vb).dense()


def _gradient_and_diagonal(U, Vb, g, e):
    """J^T r and diag(J^T J), each (ng + 6 V,)."""
    return (np.concatenate([g, e.reshape(-1)]),
            np.concatenate([np.diag(U), np.einsum("vii->vi", Vb).reshape(-1)]))


def _scaled_gradient(grad, diag, cost):
    """max_i |J_i^T r| / (|J_i| |r|): the cosine between the residual and each column."""
    return float(np.max(np.abs(grad) / np.maximum(np.sqrt(diag), 1e-300))) / \
        max(np.sqrt(cost), 1e-300)


def levenberg_marquardt(normal, x0, ng, max_iter=200, gtol=1e-12, ftol=1e-18, xtol=1e-15,
                        noise=1e-13):
    """Minimise |r(x)|^2 with x = (global (ng,), poses (V, 6) flattened).

    Parameters
    ----------
    normal : callable x -> (r, cost, U, W, Vb, g, e), the residuals, |r|^2 and the blocks of
        the normal equations (module docstring); ``normal(x, False)`` returns (r, cost)
    x0 : (ng + 6 V,) start
    max_iter : accepted or rejected steps at most
    gtol : converged when every column of J is this close to orthogonal to r
        (:func:`_scaled_gradient`); ftol : or, after one last step, when the step would
        decrease the cost by less than ftol relative (predicted); xtol : or when a rejected
        step is below xtol (|x| + xtol)
    noise : the relative rounding of the cost (residuals of 0.1 px on coordinates of 1000 px
        carry about 1e-13 px each, 1e-12 of themselves): a step whose predicted decrease is
        below it is taken unless the cost rises by more (its change is not measurable, the
        model's is trusted); rejecting it would only raise the damping at the optimum

    Returns
    -------
    LMResult
    """
    x = np.array(x0, dtype=np.float64)
    eq = normal(x)
    lam, nfev, niter, converged = 1e-4, 1, 0, False
    for _ in range(max_iter):
        r, cost, U, W, Vb, g, e = eq
        grad, diag = _gradient_and_diagonal(U, Vb, g, e)
        if _scaled_gradient(grad, diag, cost) <= gtol:
            converged = True
            break
        dg, dv = schur_solve(U, W, Vb, g, e, lam)
        dx = np.concatenate([dg, dv.reshape(-1)])
        # predicted decrease of the cost: -2 J^T r . dx - |J dx|^2 = -g . dx + lam dx D dx
        trial = x + dx
        pred = -grad @ dx + lam * np.sum(diag * dx * dx)
        if pred <= ftol * cost:
            # a step this small is below what the cost can show (rounding) and well inside
            # the region where the quadratic model holds: take it and stop
            if np.all(np.isfinite(trial)):
                x, eq = trial, normal(trial)        # the blocks: for the covariance
                nfev += 1
            converged = True
            break
        # the Jacobian with the residuals: a step is accepted far more often than not
        eq_t = normal(trial) if np.all(np.isfinite(dx)) else None
        nfev += 1
        if eq_t is not None and (eq_t[1] <= cost or pred <= noise * cost and
                                 eq_t[1] <= (1.0 + noise) * cost):
            x, eq = trial, eq_t
            niter += 1
            lam = max(lam / 10.0, 1e-15)
        elif np.linalg.norm(dx) <= xtol * (np.linalg.norm(x) + xtol) or lam > 1e16:
            converged = lam <= 1e16             # no smaller step decreases the cost
            break
        else:
            lam *= 10.0
    return LMResult(x=x, fun=eq[0], nfev=nfev, niter=niter, converged=converged,
                    normal=eq if len(eq) > 2 else None)
