"""Pure functions of the SOFNN forward pass and its analytic Jacobian (design note S1–S6′).

All arrays are in *scaled* units (inputs and outputs mapped to [0, 1] by
:class:`MinMaxScaling`). Shapes: ``X`` (T, n) inputs, ``centres`` and ``widths`` (l, n),
``weights`` (l, m) for constant (zero-order, the paper) consequents or (l, n+1, m) for
first-order (linear, Takagi–Sugeno–Kang) consequents, where ``weights[j, 0, k]`` is the
constant term w_jk0 and ``weights[j, 1+i, k]`` the slope w_jki on the scaled input x̃_i; n
inputs, l rules, m outputs. Every function dispatches on ``weights.ndim``.

The parameter vector Φ is ordered ``[W row-major, C (l×n) row-major, Σ (l×n) row-major]``
(design note §3.3), so P = l(2n + m) (constant) or l(2n + m(n+1)) (linear).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from tireforce.nrt import borrowed

__all__ = [
    "MinMaxScaling",
    "fit_scaling",
    "rule_exponents",
    "rule_exponents_fast",
    "rule_outputs",
    "forward",
    "rule_consequents",
    "consequent_regressors",
    "outputs_from_rules",
    "predict_one_linear_kernel",
    "jacobian_factors",
    "output_jacobian",
    "predict_one_kernel",
    "rule_outputs_one_kernel",
    "pack",
    "unpack",
]


@dataclass(frozen=True, slots=True)
class MinMaxScaling:
    """Affine map of raw values to [0, 1] (design note §3.5): ``scaled = (raw - low) / span``.

    Attributes
    ----------
    low : ndarray, shape (d,)
        Minimum of the fitting data [unit of the feature].
    span : ndarray, shape (d,)
        ``max - min`` of the fitting data; 1 for a constant feature (A25) [unit of the feature].
    """

    low: np.ndarray
    span: np.ndarray

    def forward(self, raw: np.ndarray) -> np.ndarray:
        """Raw → scaled [-]."""
        return (raw - self.low) / self.span

    def inverse(self, scaled: np.ndarray) -> np.ndarray:
        """Scaled [-] → raw."""
        return scaled * self.span + self.low


def fit_scaling(data: np.ndarray) -> MinMaxScaling:
    """Fit min–max limits column-wise; a (near-)constant column gets span 1 (A25).

    Parameters
    ----------
    data : ndarray, shape (N, d)
        Raw fitting data, finite.

    Returns
    -------
    MinMaxScaling
    """
    low = data.min(axis=0).astype(float)
    span = data.max(axis=0) - low
    tiny = 1e-12 * np.maximum(1.0, np.abs(low))
    span = np.where(span > tiny, span, 1.0).astype(float)
    return MinMaxScaling(low=low, span=span)


def rule_exponents(X: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """z_tj = −Σ_i (x_ti − c_ji)² / σ_ji² (S2), direct form, shape (T, l)."""
    D = (X[:, None, :] - centres[None, :, :]) / widths[None, :, :]
    return -np.einsum("tli,tli->tl", D, D)


def rule_exponents_fast(X: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Same as :func:`rule_exponents` by the expanded square (BLAS; for large batches).

    z = −(x²·(1/σ²)ᵀ − 2x·(c/σ²)ᵀ + Σ c²/σ²); identical up to rounding (≈1e-12 relative in
    scaled units), clipped at ≤ 0.
    """
    inv2 = 1.0 / (widths * widths)
    z = (X * X) @ inv2.T
    z -= 2.0 * (X @ (centres * inv2).T)
    z += np.sum(centres * centres * inv2, axis=1)
    np.maximum(z, 0.0, out=z)
    return -z


def rule_outputs(z: np.ndarray, normalized: bool) -> np.ndarray:
    """Rule-layer outputs from the exponents: softmax(z) (S3) or φ = exp(z) (S2).

    The softmax subtracts max z first, so it never underflows to 0/0 (design note §3.2).
    """
    if normalized:
        e = np.exp(z - z.max(axis=1, keepdims=True))
        return e / e.sum(axis=1, keepdims=True)
    return np.exp(z)


def rule_consequents(X: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Rule outputs f_tjk: w_jk (constant) or w_jk0 + Σ_i w_jki x̃_ti (linear), (T, l, m)."""
    if weights.ndim == 2:
        return np.broadcast_to(weights[None, :, :], (X.shape[0],) + weights.shape)
    return weights[None, :, 0, :] + np.einsum("ti,jik->tjk", X, weights[:, 1:, :])


def consequent_regressors(H: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Regressors of the linear consequents, G_t,(j(n+1)+i) = h_tj·[1, x̃_t]_i, (T, l(n+1)).

    y = G · W.reshape(l(n+1), m), so with the premises fixed the consequents are a linear
    least-squares problem (the S16b refit over l(n+1) regressors; Jang's ANFIS hybrid rule).
    """
    T = X.shape[0]
    Xa = np.empty((T, X.shape[1] + 1))
    Xa[:, 0] = 1.0
    Xa[:, 1:] = X
    return (H[:, :, None] * Xa[:, None, :]).reshape(T, -1)


def outputs_from_rules(H: np.ndarray, X: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Output layer S4: y = H W (constant) or y_k = Σ_j h_j f_jk (linear), shape (T, m)."""
    if weights.ndim == 2:
        return H @ weights
    l, n1, m = weights.shape
    # y_k = Σ_j h_j w_jk0 + Σ_i x̃_i (Σ_j h_j w_jki): two BLAS products and one batched
    # (1×n)(n×m) product; the same sum as G·W without building G (T × l(n+1)), faster
    Z = (H @ weights[:, 1:, :].reshape(l, (n1 - 1) * m)).reshape(-1, n1 - 1, m)
    return H @ weights[:, 0, :] + np.matmul(X[:, None, :], Z)[:, 0, :]


def forward(
    X: np.ndarray,
    centres: np.ndarray,
    widths: np.ndarray,
    weights: np.ndarray,
    normalized: bool,
    fast: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Forward pass S1–S4: returns ``(H, Y)``, rule outputs (T, l) and outputs (T, m)."""
    z = (rule_exponents_fast if fast else rule_exponents)(X, centres, widths)
    H = rule_outputs(z, normalized)
    return H, outputs_from_rules(H, X, weights)


def jacobian_factors(
    X: np.ndarray,
    centres: np.ndarray,
    widths: np.ndarray,
    weights: np.ndarray,
    normalized: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The factors of the analytic output Jacobian ∂y/∂Φ (S6, S6′).

    Every premise column is a product of a (sample, output, rule) factor and a (sample, rule,
    input) factor: ∂y_k/∂c_ij = a_kj u_ji and ∂y_k/∂σ_ij = a_kj v_ji with

    - a_kj = 2 (f_jk − y_k) h_j (normalized, S6) or 2 f_jk φ_j (S6′), f_jk the rule output
      (w_jk, or w_jk0 + Σ_i w_jki x̃_i for linear consequents);
    - u_ji = (x_i − c_ij)/σ_ij² and v_ji = u_ji (x_i − c_ij)/σ_ij;

    and the weight columns are ∂y_k/∂w_rk = R_r (R = h for constant consequents, h_j·[1, x̃]
    for linear ones), zero for the other outputs. :func:`output_jacobian` expands them into
    rows; the LM quasi-Hessian (:func:`tireforce.sofnn._lm.quasi_hessian`) sums them without
    building the rows.

    Returns
    -------
    A : ndarray, shape (T, m, l)
        a_tkj.
    U : ndarray, shape (T, l, 2, n)
        ``U[:, :, 0]`` the u_tji, ``U[:, :, 1]`` the v_tji.
    R : ndarray, shape (T, l) or (T, l(n+1))
        Regressors of the output weights.
    H : ndarray, shape (T, l)
        Rule outputs (normalized or φ).
    Y : ndarray, shape (T, m)
        Network outputs.
    """
    T, n = X.shape
    l = centres.shape[0]
    m = weights.shape[-1]
    diff = X[:, None, :] - centres[None, :, :]  # (T, l, n)
    inv2 = 1.0 / (widths * widths)  # (l, n)
    U = np.empty((T, l, 2, n))
    q = np.multiply(diff, inv2, out=U[:, :, 0, :])  # (x − c)/σ²
    z = -np.einsum("tli,tli->tl", q, diff)
    H = rule_outputs(z, normalized)
    if weights.ndim == 2:
        R = H  # regressors of the output weights
        Y = H @ weights
        Ft = weights.T[None, :, :]  # f_jk = w_jk, as (1, m, l)
    else:
        R = consequent_regressors(H, X)
        Y = R @ weights.reshape(-1, m)
        Ft = rule_consequents(X, weights).transpose(0, 2, 1)  # (T, m, l)
    if normalized:
        # (f_jk − y_k) h_j            (S6)
        A = (Ft - Y[:, :, None]) * H[:, None, :]  # (T, m, l)
    else:
        # f_jk φ_j                    (S6′)
        A = Ft * H[:, None, :]
    A *= 2.0
    np.multiply(q, diff / widths, out=U[:, :, 1, :])  # (x − c)²/σ³
    return A, U, R, H, Y


def output_jacobian(
    X: np.ndarray,
    centres: np.ndarray,
    widths: np.ndarray,
    weights: np.ndarray,
    normalized: bool,
    with_weights: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Analytic output Jacobian ∂y/∂Φ (S6, S6′), one row per (sample, output).

    The rows expanded from :func:`jacobian_factors`: ∂y_k/∂c_ij = 2 (f_jk − y_k) h_j
    (x_i − c_ij)/σ_ij² (normalized; 2 f_jk φ_j (…) without normalization), ∂y_k/∂σ_ij =
    the same × (x_i − c_ij)/σ_ij, ∂y_k/∂w_jk = h_j (constant) or ∂y_k/∂w_jki = h_j x̃_i
    (linear, x̃_0 = 1).

    Parameters
    ----------
    with_weights : bool
        False: only the premise columns [C, Σ] (the hybrid step's LM half).

    Returns
    -------
    J : ndarray, shape (T·m, P)
        Row ``t·m + k`` is ∂y_tk/∂Φ with Φ = [W, C, Σ] (the W&Y row is its negative, S6);
        without the W columns when ``with_weights`` is False.
    H : ndarray, shape (T, l)
        Rule outputs (normalized or φ).
    Y : ndarray, shape (T, m)
        Network outputs.
    """
    T, n = X.shape
    l = centres.shape[0]
    m = weights.shape[-1]
    A, U, R, H, Y = jacobian_factors(X, centres, widths, weights, normalized)
    nw = weights.size if with_weights else 0
    ln = l * n
    J = np.empty((T, m, nw + 2 * ln))
    if with_weights:
        J_w = J[:, :, :nw].reshape(T, m, R.shape[1], m)  # views of the preallocated rows
        J_w[...] = 0.0
        for k in range(m):
            J_w[:, k, :, k] = R  # ∂y_k/∂w = h_j (·x̃_i), zero for the other outputs
    J_c = J[:, :, nw : nw + ln].reshape(T, m, l, n)
    J_s = J[:, :, nw + ln :].reshape(T, m, l, n)
    np.multiply(A[:, :, :, None], U[:, None, :, 0, :], out=J_c)  # 2A(x − c)/σ²
    np.multiply(A[:, :, :, None], U[:, None, :, 1, :], out=J_s)  # 2A(x − c)²/σ³
    return J.reshape(T * m, nw + 2 * ln), H, Y


def pack(weights: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Φ = [W, C, Σ] flattened row-major (§3.3)."""
    return np.concatenate([weights.ravel(), centres.ravel(), widths.ravel()])


def unpack(
    phi: np.ndarray, l: int, n: int, m: int, linear: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`pack`: returns ``(weights, centres, widths)`` (copies).

    ``linear``: the weights are first-order consequents, shape (l, n+1, m).
    """
    wshape = (l, n + 1, m) if linear else (l, m)
    a = int(np.prod(wshape))
    b = a + l * n
    return (
        phi[:a].reshape(wshape).copy(),
        phi[a:b].reshape(l, n).copy(),
        phi[b:].reshape(l, n).copy(),
    )


@numba.njit(cache=True, nogil=True, fastmath=False)
def rule_outputs_one_kernel(xs, centres, inv_widths, normalized, h):  # pragma: no cover - jit
    """Rule outputs of one scaled sample into ``h`` (l,) (S1–S3); returns log Σφ."""
    l, n = centres.shape
    zmax = -np.inf
    for j in range(l):
        s = 0.0
        for i in range(n):
            d = (xs[i] - centres[j, i]) * inv_widths[j, i]
            s += d * d
        h[j] = -s
        if -s > zmax:
            zmax = -s
    if normalized:
        tot = 0.0
        for j in range(l):
            h[j] = np.exp(h[j] - zmax)
            tot += h[j]
        for j in range(l):
            h[j] /= tot
        return zmax + np.log(tot)
    tot = 0.0
    for j in range(l):
        h[j] = np.exp(h[j])
        tot += h[j]
    return np.log(tot) if tot > 0.0 else -np.inf


@numba.njit(cache=True, nogil=True)
def _scaled_input(x, x_low, x_span, n_inputs, xs):  # pragma: no cover - jit
    """Check one raw sample (length, finite) and scale it to the network's [0, 1] range,
    into ``xs``."""
    n = x.shape[0]
    if n != n_inputs:
        raise ValueError("predict_one: x has the wrong length")
    for i in range(n):
        if not np.isfinite(x[i]):
            raise ValueError("predict_one: x is not finite")
        xs[i] = (x[i] - x_low[i]) / x_span[i]
    return xs


@numba.njit(cache=True, nogil=True)
def predict_one_into(
    x, x_low, x_span, centres, inv_widths, weights, y_low, y_span, normalized, xs, h, out
):  # pragma: no cover - jit
    """:func:`predict_one_kernel` with the scaled input's work array ``xs``."""
    _scaled_input(x, x_low, x_span, centres.shape[1], xs)
    rule_outputs_one_kernel(xs, centres, inv_widths, normalized, h)
    l, m = weights.shape
    for k in range(m):
        s = 0.0
        for j in range(l):
            s += weights[j, k] * h[j]
        out[k] = s * y_span[k] + y_low[k]
    return out


@numba.njit(cache=True, nogil=True)
def predict_one_linear_into(
    x, x_low, x_span, centres, inv_widths, weights, y_low, y_span, normalized, xs, h, out
):  # pragma: no cover - jit
    """:func:`predict_one_linear_kernel` with the scaled input's work array ``xs``."""
    _scaled_input(x, x_low, x_span, centres.shape[1], xs)
    rule_outputs_one_kernel(xs, centres, inv_widths, normalized, h)
    l = weights.shape[0]
    m = weights.shape[2]
    for k in range(m):
        out[k] = 0.0
    for j in range(l):  # out_k = Σ_j h_j (w_jk0 + Σ_i w_jki x̃_i), contiguous in k
        hj = h[j]
        for k in range(m):
            out[k] += hj * weights[j, 0, k]
        for i in range(xs.shape[0]):
            c = hj * xs[i]
            for k in range(m):
                out[k] += c * weights[j, 1 + i, k]
    for k in range(m):
        out[k] = out[k] * y_span[k] + y_low[k]
    return out


@numba.njit(cache=True, nogil=True)
def predict_one_kernel(
    x, x_low, x_span, centres, inv_widths, weights, y_low, y_span, normalized, h, out
):  # pragma: no cover - jit
    """Raw sample → raw prediction (scaling, S1–S4, unscaling), no allocation but ``out``
    and the scaled input."""
    xs = np.empty(x.shape[0])
    return predict_one_into(
        x, x_low, x_span, centres, inv_widths, weights, y_low, y_span, normalized, xs, h, out
    )


@numba.njit(cache=True, nogil=True)
def predict_one_linear_kernel(
    x, x_low, x_span, centres, inv_widths, weights, y_low, y_span, normalized, h, out
):  # pragma: no cover - jit
    """As :func:`predict_one_kernel` for linear consequents, ``weights`` (l, n+1, m)."""
    xs = np.empty(x.shape[0])
    return predict_one_linear_into(
        x, x_low, x_span, centres, inv_widths, weights, y_low, y_span, normalized, xs, h, out
    )


@numba.njit(cache=True, nogil=True)
def predict_rows_kernel(
    X, x_low, x_span, centres, inv_widths, weights, y_low, y_span, normalized, h, OUT
):  # pragma: no cover - jit
    """:func:`predict_one_kernel` over every row of ``X`` (the per-sample code, compiled
    once), with one scaled-input work array and borrowed views (:mod:`tireforce.nrt`)."""
    X, x_low, x_span, centres = borrowed(X), borrowed(x_low), borrowed(x_span), borrowed(centres)
    inv_widths, weights, y_low = borrowed(inv_widths), borrowed(weights), borrowed(y_low)
    y_span, h, OUT = borrowed(y_span), borrowed(h), borrowed(OUT)
    xs = np.empty(X.shape[1])
    for i in range(X.shape[0]):
        predict_one_into(X[i], x_low, x_span, centres, inv_widths, weights, y_low, y_span,
                          normalized, xs, h, OUT[i])  # fmt: skip


@numba.njit(cache=True, nogil=True)
def predict_rows_linear_kernel(
    X, x_low, x_span, centres, inv_widths, weights, y_low, y_span, normalized, h, OUT
):  # pragma: no cover - jit
    """:func:`predict_one_linear_kernel` over every row of ``X`` (as
    :func:`predict_rows_kernel`)."""
    X, x_low, x_span, centres = borrowed(X), borrowed(x_low), borrowed(x_span), borrowed(centres)
    inv_widths, weights, y_low = borrowed(inv_widths), borrowed(weights), borrowed(y_low)
    y_span, h, OUT = borrowed(y_span), borrowed(h), borrowed(OUT)
    xs = np.empty(X.shape[1])
    for i in range(X.shape[0]):
        predict_one_linear_into(X[i], x_low, x_span, centres, inv_widths, weights, y_low,
                                 y_span, normalized, xs, h, OUT[i])  # fmt: skip
