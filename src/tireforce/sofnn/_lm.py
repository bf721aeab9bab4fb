"""The improved Levenberg–Marquardt step (design note S5–S10, §4).

Quasi-Hessian Q = Σ_p Σ_k j_pkᵀ j_pk and gradient g = Σ_p Σ_k j_pkᵀ e_pk (S7–S8) are
accumulated chunk by chunk (Wilamowski & Yu 2010): for a chunk of samples the factors of the
analytic Jacobian (S6) are built and Q, g summed from them by BLAS (:func:`quasi_hessian`),
which is the same sum as the row-by-row accumulation up to rounding, so the whole Jacobian is
never stored (memory O(chunk·l·(n + m + l) + P²)).

The update is written with J = ∂y/∂Φ, so ``Φ ← Φ + (Q + μI)⁻¹ Jᵀe`` (S9, A4), solved by a
Cholesky factorisation; a failed factorisation counts as a rejected trial (more damping).

For first-order (linear) consequents :func:`hybrid_step` is the default (Jang's ANFIS hybrid
rule): the consequents by ridge least squares with the premises fixed, then one LM step on
the premises (C, Σ) only, so Q is 2ln × 2ln instead of l(2n + m(n+1)) square.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError, cho_factor, cho_solve

from tireforce.sofnn._network import (
    consequent_regressors,
    forward,
    jacobian_factors,
    output_jacobian,
    pack,
    rule_exponents_fast,
    rule_outputs,
    unpack,
)

__all__ = [
    "LMSettings",
    "LMResult",
    "sse",
    "quasi_hessian",
    "lm_step",
    "consequent_least_squares",
    "hybrid_step",
]


@dataclass(frozen=True, slots=True)
class LMSettings:
    """Damping schedule (S10) and constraints (§3.4); defaults of MATLAB ``trainlm`` (A5).

    Attributes
    ----------
    mu_dec, mu_inc : float
        Factors applied to μ after an accepted / rejected trial [-].
    mu_min, mu_max : float
        Bounds of μ [-].
    max_trials : int
        Trial solves per step before giving up (the parameters are then unchanged).
    sigma_min : float
        Lower bound of the widths, in scaled units [-].
    chunk : int
        Samples per Jacobian chunk in the Q/g accumulation.
    weight_bounds : tuple of float or None
        Box the output weights are projected onto after each trial (normalized net:
        [−0.5, 1.5] scaled, the clip of S15 applied to every weight) [scaled output units].
    """

    mu_dec: float = 0.1
    mu_inc: float = 10.0
    mu_min: float = 1e-8
    mu_max: float = 1e10
    max_trials: int = 5
    sigma_min: float = 0.02
    chunk: int = 1024
    weight_bounds: tuple[float, float] | None = None


@dataclass(frozen=True, slots=True)
class LMResult:
    """Outcome of one LM step: new parameters, damping, SSE before/after, accepted flag."""

    weights: np.ndarray
    centres: np.ndarray
    widths: np.ndarray
    mu: float
    sse_before: float
    sse_after: float
    accepted: bool
    trials: int


def sse(X, D, centres, widths, weights, normalized, chunk=65536) -> float:
    """Sum of squared errors Σ_p Σ_k (d_pk − y_pk)² (S5), chunked forward pass."""
    total = 0.0
    for a in range(0, X.shape[0], chunk):
        _, Y = forward(X[a : a + chunk], centres, widths, weights, normalized, fast=True)
        E = D[a : a + chunk] - Y
        total += float(np.einsum("tk,tk->", E, E))
    return total


def quasi_hessian(X, D, centres, widths, weights, normalized, chunk=1024, with_weights=True):
    """Q, g and SSE on the given samples (S7–S8), accumulated over chunks of samples.

    Q = JᵀJ and g = Jᵀe are summed from the factors of the Jacobian
    (:func:`~tireforce.sofnn._network.jacobian_factors`), never from its T·m rows: with
    B_t = A_tᵀA_t (l × l), the premise block is Q_θθ[(j,·),(q,·)] = Σ_t B_tjq u_tjᵀu_tq
    (one BLAS product per rule j over the rules q ≥ j; the lower triangle mirrored), the
    weight block is (RᵀR) ⊗ I_m (a weight of output k moves only y_k) and the cross block
    Σ_t R_tr a_tkq u_tq. That is m× fewer flops for Q_θθ than the rows' JᵀJ, half again by
    the symmetry, and the rows are never written. The same sums as JᵀJ up to rounding.
    With one output (m = 1) the rows are the samples and one BLAS ``JᵀJ`` per chunk of
    :func:`~tireforce.sofnn._network.output_jacobian` rows is faster (measured), so that
    is used.

    ``with_weights=False`` restricts Q and g to the premise parameters [C, Σ].

    Returns
    -------
    Q : ndarray, shape (P, P)
    g : ndarray, shape (P,)
        Jᵀe with J = ∂y/∂Φ and e = d − y.
    sse : float
    """
    l, n = centres.shape
    m = weights.shape[-1]
    if m == 1:
        return _quasi_hessian_rows(X, D, centres, widths, weights, normalized, chunk, with_weights)
    n2, ln = 2 * n, l * n
    nr = weights.size // m  # weight regressors per output
    Qpp = np.zeros((2 * ln, 2 * ln))  # premise block, rows and columns ordered (rule, c/σ, i)
    gp = np.zeros((l, n2))
    Qwp = np.zeros((nr * m, 2 * ln)) if with_weights else None
    Qrr = np.zeros((nr, nr))
    gw = np.zeros((nr, m))
    total = 0.0
    for a in range(0, X.shape[0], chunk):
        A, U, R, _, Y = jacobian_factors(X[a : a + chunk], centres, widths, weights, normalized)
        T = Y.shape[0]
        E = D[a : a + chunk] - Y
        U = U.reshape(T, l, n2)
        B = np.matmul(A.transpose(0, 2, 1), A)  # (T, l, l): Σ_k a_tkj a_tkq
        for j in range(l):
            V = U[:, j:, :] * B[:, j, j:, None]
            Qpp[j * n2 : (j + 1) * n2, j * n2 :] += U[:, j, :].T @ V.reshape(T, -1)
        c = np.einsum("tkj,tk->tj", A, E)
        gp += np.einsum("tj,tjr->jr", c, U)
        if with_weights:
            Qrr += R.T @ R
            gw += R.T @ E
            for j in range(l):
                M = (R[:, :, None] * A[:, None, :, j]).reshape(T, nr * m)
                Qwp[:, j * n2 : (j + 1) * n2] += M.T @ U[:, j, :]
        total += float(np.einsum("tk,tk->", E, E))
    lower = np.tril_indices(2 * ln, -1)
    Qpp[lower] = Qpp.T[lower]
    # (rule, c/σ, i) -> Φ's order [C (l×n), Σ (l×n)]
    perm = np.arange(2 * ln).reshape(l, 2, n).transpose(1, 0, 2).ravel()
    Qt = Qpp[np.ix_(perm, perm)]
    gt = gp.ravel()[perm]
    if not with_weights:
        return Qt, gt, total
    nw = nr * m
    Q = np.empty((nw + 2 * ln, nw + 2 * ln))
    Q[:nw, :nw] = np.kron(Qrr, np.eye(m))
    Q[:nw, nw:] = Qwp[:, perm]
    Q[nw:, :nw] = Q[:nw, nw:].T
    Q[nw:, nw:] = Qt
    return Q, np.concatenate([gw.ravel(), gt]), total


def _quasi_hessian_rows(X, D, centres, widths, weights, normalized, chunk, with_weights):
    """:func:`quasi_hessian` from the Jacobian's rows, chunk by chunk (``Q += J_cᵀJ_c``)."""
    P = 2 * centres.size + (weights.size if with_weights else 0)
    Q = np.zeros((P, P))
    g = np.zeros(P)
    total = 0.0
    for a in range(0, X.shape[0], chunk):
        J, _, Y = output_jacobian(
            X[a : a + chunk], centres, widths, weights, normalized, with_weights
        )
        E = (D[a : a + chunk] - Y).ravel()
        Q += J.T @ J
        g += J.T @ E
        total += float(E @ E)
    return Q, g, total


def lm_step(
    X,
    D,
    centres,
    widths,
    weights,
    normalized,
    mu,
    settings: LMSettings,
    weights_only=False,
    premises_only=False,
) -> LMResult:
    """One improved-LM step with the trial-and-error damping schedule (S9–S10).

    A trial is accepted only if every parameter is finite and the SSE on ``(X, D)``
    decreases strictly, so an accepted step never increases the loss on these samples.
    ``weights_only`` freezes centres and widths (the W block of Q and g only);
    ``premises_only`` freezes the weights (the [C, Σ] block, computed without the W columns).
    """
    l, n = centres.shape
    m = weights.shape[-1]
    linear = weights.ndim == 3
    Q, g, sse0 = quasi_hessian(
        X, D, centres, widths, weights, normalized, settings.chunk, not premises_only
    )
    phi = pack(weights, centres, widths)
    offset = weights.size if premises_only else 0
    free = Q.shape[0] if premises_only else (weights.size if weights_only else phi.size)
    Q, g = Q[:free, :free].copy(), g[:free]
    eye = np.arange(free)
    diag = Q[eye, eye].copy()
    for trial in range(1, settings.max_trials + 1):
        Q[eye, eye] = diag + mu
        try:
            step = cho_solve(cho_factor(Q, lower=False, check_finite=False), g, check_finite=False)
        except (LinAlgError, ValueError):
            mu = min(max(mu, settings.mu_min, 1e-12) * settings.mu_inc, settings.mu_max)
            continue
        cand = phi.copy()
        cand[offset : offset + free] += step
        if not np.all(np.isfinite(cand)):
            mu = min(max(mu, settings.mu_min, 1e-12) * settings.mu_inc, settings.mu_max)
            continue
        W1, C1, S1 = unpack(cand, l, n, m, linear)
        np.maximum(S1, settings.sigma_min, out=S1)  # §3.4 width lower bound
        if settings.weight_bounds is not None:
            np.clip(W1, *settings.weight_bounds, out=W1)
        sse1 = sse(X, D, C1, S1, W1, normalized)
        if np.isfinite(sse1) and sse1 < sse0:
            mu = max(mu * settings.mu_dec, settings.mu_min)
            return LMResult(W1, C1, S1, mu, sse0, sse1, True, trial)
        mu = min(max(mu, settings.mu_min, 1e-12) * settings.mu_inc, settings.mu_max)
    return LMResult(weights, centres, widths, mu, sse0, sse0, False, settings.max_trials)


def consequent_least_squares(X, D, centres, widths, weights, normalized, ridge, chunk=4096):
    """Linear consequents by ridge least squares with the premises fixed (S16b over l(n+1)).

    W = argmin ‖D − G W‖² + λ‖W − W₀‖² with G = h_j·[1, x̃] (:func:`consequent_regressors`),
    the normal equations accumulated over chunks of samples. Since W₀ is feasible, the SSE
    at W is never above the SSE at W₀.

    Returns
    -------
    weights : ndarray, shape (l, n+1, m)
    sse0 : float
        SSE at the incoming ``weights`` (S5), from the same pass.
    """
    l, n1, m = weights.shape
    r = l * n1
    A = np.zeros((r, r))
    b = np.zeros((r, m))
    W0 = weights.reshape(r, m)
    sse0 = 0.0
    for a in range(0, X.shape[0], chunk):
        Xc, Dc = X[a : a + chunk], D[a : a + chunk]
        H = rule_outputs(rule_exponents_fast(Xc, centres, widths), normalized)
        G = consequent_regressors(H, Xc)
        A += G.T @ G
        b += G.T @ Dc
        E = Dc - G @ W0
        sse0 += float(np.einsum("tk,tk->", E, E))
    A[np.diag_indices(r)] += ridge
    b += ridge * W0
    try:
        W = cho_solve(cho_factor(A, lower=False, check_finite=False), b, check_finite=False)
    except (LinAlgError, ValueError):
        W = np.linalg.lstsq(A, b, rcond=None)[0]
    if not np.all(np.isfinite(W)):
        return weights.copy(), sse0
    return W.reshape(l, n1, m), sse0


def hybrid_step(
    X, D, centres, widths, weights, normalized, mu, settings: LMSettings, ridge
) -> LMResult:
    """ANFIS-style hybrid step for linear consequents (Jang 1993).

    1. consequents by ridge least squares toward the current ones (premises fixed);
    2. one improved-LM step (S9–S10) on the premises (C, Σ) only, the consequents fixed.

    Neither half can increase the SSE on ``(X, D)``. ``sse_before`` is the SSE at the
    incoming parameters, ``accepted`` that of the LM half.
    """
    W1, sse0 = consequent_least_squares(
        X, D, centres, widths, weights, normalized, ridge, max(settings.chunk, 1)
    )
    res = lm_step(X, D, centres, widths, W1, normalized, mu, settings, premises_only=True)
    if res.sse_before > sse0:  # the LS half lost to rounding: keep the incoming consequents
        res = lm_step(X, D, centres, widths, weights, normalized, mu, settings, premises_only=True)
    return LMResult(
        res.weights,
        res.centres,
        res.widths,
        res.mu,
        sse0,
        res.sse_after,
        res.accepted,
        res.trials,
    )
