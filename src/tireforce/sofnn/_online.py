"""`SOFNNNetwork`: the self-organizing fuzzy neural network, its state and online learning.

Design note §3–7 (S1–S16). The river face of the SOFNN: ``learn_one(x, y)`` /
``predict_one(x)``, O(1) memory in the stream length (a ring buffer of ``window`` samples;
the history is capped at ``history_size`` entries), plus ``predict_rows`` and the saved form.
No scikit-learn and no SciPy at import: a trained model is run (``tireforce estimate``)
without either; :class:`tireforce.sofnn.SOFNNRegressor` (``_regressor.py``) adds the
scikit-learn estimator API on top of this class.

Threads: the window matrices are small (P ≤ 500), where multi-threaded BLAS only costs (two
OpenBLAS pools oversubscribe 2 cores, design note §12). So ``learn_one`` enters the
``threadpool_limits(blas_threads)`` limit (1 by default) only around its LM steps;
``predict_one`` is a numba kernel that calls no BLAS at all.
"""

from __future__ import annotations

import inspect
import json
import math
from collections import deque
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from tireforce.errors import ModelFileError
from tireforce.sofnn._network import (
    MinMaxScaling,
    consequent_regressors,
    fit_scaling,
    forward,
    outputs_from_rules,
    predict_one_kernel,
    predict_one_linear_kernel,
    predict_rows_kernel,
    predict_rows_linear_kernel,
    rule_exponents,
    rule_outputs,
    rule_outputs_one_kernel,
)
from tireforce.sofnn._structure import (
    StructureContext,
    contribution_share,
    make_policy,
    new_neuron,
    pruning_index,
    refit_weights,
)

__all__ = ["SOFNNNetwork", "FORMAT_VERSION", "NotFittedError"]

FORMAT_VERSION = 1

_HISTORY_KEYS = ("sample", "loss", "damping", "check_sample", "n_rules", "epoch_loss")

_controller = None


class NotFittedError(ValueError, AttributeError):
    """A network used before it has learned anything (the bases of scikit-learn's
    ``NotFittedError``, which :class:`~tireforce.sofnn.SOFNNRegressor` raises instead)."""


def _blas_limit(n_threads):
    """Context manager limiting BLAS and OpenMP threads (threadpoolctl); no-op for ``None``."""
    global _controller
    if n_threads is None:
        return nullcontext()
    from threadpoolctl import ThreadpoolController

    if _controller is None:
        _controller = ThreadpoolController()
    # every pool (BLAS and OpenMP): k-means in the init uses OpenMP threads as well
    return _controller.limit(limits=int(n_threads))


class SOFNNNetwork:
    """Self-organizing fuzzy neural network, online face (LM-MMSOFNN building block).

    Everything but scikit-learn: the hyper-parameters, the network state, sequential
    learning (``learn_one``), per-sample and row-wise prediction (``predict_one``,
    ``predict_rows``, ``predict``) and the saved form (``to_dict`` / ``from_dict``,
    ``save`` / ``load``). :class:`~tireforce.sofnn.SOFNNRegressor` is this network with
    the scikit-learn estimator API (``fit``, ``partial_fit``, validated ``predict``,
    ``get_params`` / ``set_params``). A saved network is restored as this class, so a
    model is run without importing scikit-learn or SciPy (SciPy is imported at the first
    LM step of ``learn_one``; scikit-learn's k-means when ``learn_one`` initialises an
    unfitted network).

    Gaussian memberships exp(−(x−c)²/σ²) (S1, A2), product rules (S2), normalized rule
    layer (S3, default) and a linear output layer (S4); centres, widths and output weights
    trained by the improved LM algorithm on a sliding window (S5–S10); rules grown by the
    NGI (S11′–S12) and pruned by the NPI (S13–S14), the output weights refitted after each
    change (S16b). Inputs and outputs are min–max scaled to [0, 1] on the first data (§3.5);
    every internal quantity (widths, errors, losses) is in those scaled units.

    Parameters
    ----------
    n_rules_init : int
        Initial rules, placed by k-means (§6.3).
    max_rules, min_rules : int
        Bounds of the rule count l_max, l_min.
    alpha, beta : float
        Growth and pruning threshold factors in (0, 1] (S12, S14).
    window : int
        Sliding-window length T [samples] (A6).
    structure : {"gated", "paper", "fixed"} or policy object
        Structure policy: the gated rule (§5.1 [R]), the paper's rule as printed, or none.
    normalized : bool
        Normalized rule layer (S3) or unnormalized (S6′).
    n_passes : int
        Sequential sliding-window passes over the data in ``fit``.
    batch_epochs : int
        Full-batch LM steps (chunked Q) after the passes in ``fit``.
    seed : int
        Seed of every random choice (k-means init and its subsample).
    lm_every : int
        One LM step every ``lm_every`` samples in sequential learning [samples].
    check_every : int
        One structure check every ``check_every`` samples [samples].
    cooldown : int
        Minimum samples between two structural changes (gated policy) [samples].
    error_target : float
        Window RMSE below which the gated policy never grows [scaled output units].
    prune_tolerance : float
        A pruning is kept only if the window SSE after refit ≤ this × before (gated).
    npi_reading : {"product", "ratio"}
        NPI as Var·Mean (S13) or Var/Mean (S13′).
    npi_horizon : int or None
        Time constant of the long-horizon rule statistics [samples]; None → 10·window.
    mu_init, mu_dec, mu_inc, mu_min, mu_max : float
        Damping schedule (S10).
    max_trials : int
        Damping trials per LM step.
    sigma_init, sigma_min : float
        Initial widths and width lower bound [scaled input units].
    ridge : float
        Ridge λ of the output-weight refit (S16b).
    weight_margin : float or None
        Normalized net only: output weights are kept in [−margin, 1 + margin] (the clip of
        S15 applied to every weight after each LM trial and refit; a normalized output is a
        convex combination of the weights, so this bounds the extrapolation); None: no box
        [scaled output units].
    min_window : int
        Samples in the window before the first LM step [samples].
    init_samples : int
        Largest subsample for the k-means initialisation in ``fit`` [samples].
    chunk_size : int
        Samples per Jacobian chunk in batch LM [samples].
    blas_threads : int or None
        BLAS and OpenMP threads while training (threadpoolctl); None leaves the process
        setting alone.
    history_size : int
        Maximum entries per history list (O(1) memory on endless streams).
    consequent : {"constant", "linear"}
        Rule outputs: constants w_jk (zero-order, the paper, default) or first-order
        Takagi–Sugeno–Kang w_jk0 + Σ_i w_jki x̃_i on the scaled inputs (not in the paper;
        see ``docs/sofnn.md``).
    consequent_fit : {"hybrid", "lm"}
        Linear consequents only: "hybrid" (default; consequents by ridge least squares,
        premises by LM, Jang's ANFIS rule) or "lm" (every parameter by LM, P = l(2n+m(n+1))).
    consequent_ridge : float
        Linear consequents only: ridge λ toward the current consequents in the least-squares
        half of the sliding-window steps (the window is short and time-correlated; a small λ
        lets slopes of unexcited directions run away) [scaled units²]. Batch epochs and
        the initial fit use ``ridge``.

    Attributes
    ----------
    centres_, widths_ : ndarray, shape (l, n)
        Rule centres and widths [scaled input units].
    weights_ : ndarray, shape (l, m), or (l, n+1, m) with ``consequent="linear"``
        Output weights [scaled output units]; linear: ``[:, 0, :]`` constant terms,
        ``[:, 1+i, :]`` slopes on the scaled input i.
    n_rules_ : int
        Current rule count l.
    mu_ : float
        Current LM damping.
    history_ : dict of list
        ``sample``/``loss``/``damping`` per LM step (loss = window MSE after the step, scaled),
        ``check_sample``/``n_rules`` per structure check, ``epoch_loss`` per batch epoch.
    n_features_in_ : int
    n_outputs_ : int
    """

    def __init__(
        self,
        n_rules_init=3,
        max_rules=20,
        min_rules=2,
        alpha=0.9,
        beta=0.1,
        window=200,
        structure="gated",
        normalized=True,
        n_passes=1,
        batch_epochs=0,
        seed=0,
        lm_every=20,
        check_every=10,
        cooldown=50,
        error_target=0.0,
        prune_tolerance=1.05,
        npi_reading="product",
        npi_horizon=None,
        mu_init=1e-3,
        mu_dec=0.1,
        mu_inc=10.0,
        mu_min=1e-8,
        mu_max=1e10,
        max_trials=5,
        sigma_init=1.0,
        sigma_min=0.02,
        ridge=1e-6,
        weight_margin=3.0,
        min_window=20,
        init_samples=2000,
        chunk_size=1024,
        blas_threads=1,
        history_size=100_000,
        consequent="constant",
        consequent_fit="hybrid",
        consequent_ridge=1.0,
    ):
        self.n_rules_init = n_rules_init
        self.max_rules = max_rules
        self.min_rules = min_rules
        self.alpha = alpha
        self.beta = beta
        self.window = window
        self.structure = structure
        self.normalized = normalized
        self.n_passes = n_passes
        self.batch_epochs = batch_epochs
        self.seed = seed
        self.lm_every = lm_every
        self.check_every = check_every
        self.cooldown = cooldown
        self.error_target = error_target
        self.prune_tolerance = prune_tolerance
        self.npi_reading = npi_reading
        self.npi_horizon = npi_horizon
        self.mu_init = mu_init
        self.mu_dec = mu_dec
        self.mu_inc = mu_inc
        self.mu_min = mu_min
        self.mu_max = mu_max
        self.max_trials = max_trials
        self.sigma_init = sigma_init
        self.sigma_min = sigma_min
        self.ridge = ridge
        self.weight_margin = weight_margin
        self.min_window = min_window
        self.init_samples = init_samples
        self.chunk_size = chunk_size
        self.blas_threads = blas_threads
        self.history_size = history_size
        self.consequent = consequent
        self.consequent_fit = consequent_fit
        self.consequent_ridge = consequent_ridge

    # ------------------------------------------------------------------ fitted state
    _not_fitted_error = NotFittedError

    def _check_fitted(self) -> None:
        """Raise ``_not_fitted_error`` unless the network has rules (``centres_``)."""
        if not hasattr(self, "centres_"):
            raise self._not_fitted_error(
                f"This {type(self).__name__} instance is not fitted yet: it has learned nothing"
            )

    def get_params(self, deep: bool = True) -> dict:
        """The hyper-parameters (the arguments of ``__init__``) by name."""
        names = [p for p in inspect.signature(SOFNNNetwork.__init__).parameters if p != "self"]
        return {name: getattr(self, name) for name in names}

    def predict(self, X):
        """Vectorised prediction S1–S4 (chunked, BLAS expanded-square form).

        Parameters
        ----------
        X : array-like, shape (N, n)

        Returns
        -------
        ndarray, shape (N, m), or (N,) when fitted with a 1-D ``y`` [units of the targets]
        """
        self._check_fitted()
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_features_in_:
            raise ValueError(f"X must have shape (N, {self.n_features_in_}), has {X.shape}")
        out = self._predict_scaled_raw(X)
        return out[:, 0] if self._y_1d else out

    # ------------------------------------------------------------------ parameters
    def _check_params(self) -> None:
        if not (1 <= int(self.min_rules) <= int(self.max_rules)):
            raise ValueError("need 1 <= min_rules <= max_rules")
        if not (1 <= int(self.n_rules_init) <= int(self.max_rules)):
            raise ValueError("need 1 <= n_rules_init <= max_rules")
        if not (0 < self.alpha <= 1 and 0 < self.beta <= 1):
            raise ValueError("alpha and beta must lie in (0, 1]")
        if int(self.window) < 2 or int(self.min_window) < 1:
            raise ValueError("window must be >= 2 and min_window >= 1")
        if int(self.lm_every) < 1 or int(self.check_every) < 1:
            raise ValueError("lm_every and check_every must be >= 1")
        if not (self.sigma_min > 0 and self.sigma_init > 0):
            raise ValueError("sigma_init and sigma_min must be > 0")
        if int(self.n_passes) < 0 or int(self.batch_epochs) < 0:
            raise ValueError("n_passes and batch_epochs must be >= 0")
        if self.consequent not in ("constant", "linear"):
            raise ValueError(f"consequent must be 'constant' or 'linear', got {self.consequent!r}")
        if self.consequent_fit not in ("hybrid", "lm"):
            raise ValueError(
                f"consequent_fit must be 'hybrid' or 'lm', got {self.consequent_fit!r}"
            )
        if not float(self.consequent_ridge) >= 0:
            raise ValueError("consequent_ridge must be >= 0")
        make_policy(self.structure, self.cooldown, self.error_target, self.prune_tolerance)
        pruning_index(np.ones(1), np.ones(1), self.npi_reading)

    def _settings(self):
        from tireforce.sofnn._lm import LMSettings  # SciPy: learning only

        return LMSettings(
            mu_dec=float(self.mu_dec),
            mu_inc=float(self.mu_inc),
            mu_min=float(self.mu_min),
            mu_max=float(self.mu_max),
            max_trials=int(self.max_trials),
            sigma_min=float(self.sigma_min),
            chunk=int(self.chunk_size),
            weight_bounds=self._weight_bounds(),
        )

    @property
    def _linear(self) -> bool:
        return self.consequent == "linear"

    def _hybrid(self) -> bool:
        return self._linear and self.consequent_fit == "hybrid"

    def _weight_bounds(self):
        # a box on slopes would not bound the output: no box for linear consequents
        if self.weight_margin is None or not self.normalized or self._linear:
            return None
        return (-float(self.weight_margin), 1.0 + float(self.weight_margin))

    def _refit(self, X, H, D, prior, window=True):
        """S16b refit, projected onto the weight box; linear consequents: ridge least
        squares over the l(n+1) regressors h_j·[1, x̃] (λ = ``consequent_ridge`` on the
        window, ``ridge`` on the initial data)."""
        ridge = max(float(self.ridge), 1e-12)
        if prior.ndim == 3:
            if window:
                ridge = max(float(self.consequent_ridge), 1e-12)
            l, n1, m = prior.shape
            G = consequent_regressors(H, X)
            return refit_weights(G, D, prior.reshape(l * n1, m), ridge).reshape(l, n1, m)
        W = refit_weights(H, D, prior, ridge)
        wb = self._weight_bounds()
        return np.clip(W, *wb) if wb is not None else W

    @property
    def n_rules_(self) -> int:
        """Current rule count l."""
        self._check_fitted()
        return int(self.centres_.shape[0])

    @property
    def history_(self) -> dict:
        """Training history (dict of lists, see the class docstring)."""
        if not hasattr(self, "_history"):
            raise self._not_fitted_error(f"{type(self).__name__} has no history before training")
        return {k: list(v) for k, v in self._history.items()}

    # ------------------------------------------------------------------ state
    def _reset(self) -> None:
        for name in (
            "centres_",
            "widths_",
            "weights_",
            "mu_",
            "n_features_in_",
            "n_outputs_",
            "n_samples_seen_",
            "_warm_X",
            "_warm_Y",
        ):
            if hasattr(self, name):
                delattr(self, name)
        self._history = {k: deque(maxlen=int(self.history_size)) for k in _HISTORY_KEYS}

    def _init_state(self, X_raw: np.ndarray, Y_raw: np.ndarray, y_1d: bool) -> None:
        """Scaling, k-means rules and refitted weights from the first data (§3.5, §6.3)."""
        self._check_params()
        n, m = X_raw.shape[1], Y_raw.shape[1]
        self._x_scale = fit_scaling(X_raw)
        self._y_scale = fit_scaling(Y_raw)
        self.n_features_in_ = n
        self.n_outputs_ = m
        self._y_1d = bool(y_1d)
        self._policy = make_policy(
            self.structure, self.cooldown, self.error_target, self.prune_tolerance
        )
        rng = np.random.default_rng(self.seed)
        Xs = self._x_scale.forward(X_raw)
        Ys = self._y_scale.forward(Y_raw)
        if Xs.shape[0] > int(self.init_samples):
            pick = np.sort(rng.choice(Xs.shape[0], int(self.init_samples), replace=False))
            Xs, Ys = Xs[pick], Ys[pick]
        n_unique = np.unique(Xs, axis=0).shape[0]
        l0 = max(1, min(int(self.n_rules_init), n_unique))
        if l0 > 1:
            from sklearn.cluster import KMeans  # fit only: estimate never loads it

            km = KMeans(n_clusters=l0, n_init=3, random_state=int(self.seed) % (2**32))
            centres = km.fit(Xs).cluster_centers_
        else:
            centres = Xs.mean(axis=0, keepdims=True)
        self.centres_ = np.ascontiguousarray(centres, dtype=float)
        self.widths_ = np.full((l0, n), float(self.sigma_init))
        H, _ = forward(Xs, self.centres_, self.widths_, np.zeros((l0, m)), self.normalized)
        prior = np.tile(Ys.mean(axis=0), (l0, 1))
        if self._linear:  # constant terms at the mean, zero slopes
            prior = np.concatenate([prior[:, None, :], np.zeros((l0, n, m))], axis=1)
        self.weights_ = self._refit(Xs, H, Ys, prior, window=False)
        self.mu_ = float(self.mu_init)
        self.n_samples_seen_ = 0
        T = int(self.window)
        self._buf_X = np.zeros((T, n))
        self._buf_Y = np.zeros((T, m))
        self._buf_len = 0
        self._buf_pos = 0
        self._h = np.empty(l0)
        self._h_mean = np.full(l0, 1.0 / l0)
        self._h_var = np.zeros(l0)
        self._refresh_cache()

    def _refresh_cache(self) -> None:
        """Contiguous copies used by the numba fast paths (after every parameter change)."""
        self._inv_w = np.ascontiguousarray(1.0 / self.widths_)
        self.centres_ = np.ascontiguousarray(self.centres_)
        self.weights_ = np.ascontiguousarray(self.weights_)
        if self._h.shape[0] != self.centres_.shape[0]:
            self._h = np.empty(self.centres_.shape[0])
        self._out = np.empty(self.weights_.shape[-1])

    def _window(self) -> tuple[np.ndarray, np.ndarray]:
        """Window samples in time order (oldest first), scaled."""
        L, T, p = self._buf_len, self._buf_X.shape[0], self._buf_pos
        if L < T:
            return self._buf_X[:L], self._buf_Y[:L]
        idx = (np.arange(T) + p) % T
        return self._buf_X[idx], self._buf_Y[idx]

    # ------------------------------------------------------------------ one online step (§7)
    def _step(self, xs: np.ndarray, ys: np.ndarray) -> None:
        """One §7 online step on a scaled sample (xs (n,), ys (m,))."""
        T = self._buf_X.shape[0]
        self._buf_X[self._buf_pos] = xs
        self._buf_Y[self._buf_pos] = ys
        self._buf_pos = (self._buf_pos + 1) % T
        self._buf_len = min(self._buf_len + 1, T)
        self.n_samples_seen_ += 1
        t = self.n_samples_seen_
        # long-horizon exponentially weighted mean/variance of h_j (§6.1 [R])
        rule_outputs_one_kernel(xs, self.centres_, self._inv_w, bool(self.normalized), self._h)
        horizon = self.npi_horizon if self.npi_horizon is not None else 10 * T
        a = 1.0 / max(float(horizon), 1.0)
        delta = self._h - self._h_mean
        self._h_mean += a * delta
        self._h_var = (1.0 - a) * (self._h_var + a * delta * delta)
        do_lm = t % int(self.lm_every) == 0 and self._buf_len >= int(self.min_window)
        do_check = (
            self._policy.name != "fixed" and t % int(self.check_every) == 0 and self._buf_len == T
        )
        if do_lm or do_check:
            with self._limit():
                if do_lm:
                    self._lm_window()
                if do_check:
                    self._structure_check()

    def _limit(self):
        return (
            nullcontext() if getattr(self, "_in_limit", False) else _blas_limit(self.blas_threads)
        )

    def _lm_window(self) -> None:
        from tireforce.sofnn._lm import hybrid_step, lm_step  # SciPy: learning only

        X, D = self._buf_X[: self._buf_len], self._buf_Y[: self._buf_len]
        args = (X, D, self.centres_, self.widths_, self.weights_, self.normalized, self.mu_)
        if self._hybrid():
            res = hybrid_step(*args, self._settings(), float(self.consequent_ridge))
        else:
            res = lm_step(*args, self._settings())
        self.centres_, self.widths_, self.weights_, self.mu_ = (
            res.centres,
            res.widths,
            res.weights,
            float(res.mu),
        )
        if res.accepted or self._hybrid():
            self._refresh_cache()
        h = self._history
        h["sample"].append(int(self.n_samples_seen_))
        h["loss"].append(res.sse_after / D.size)
        h["damping"].append(float(self.mu_))

    def _structure_check(self) -> None:
        """Growth/pruning decision and action on the full window (S11–S16)."""
        X, D = self._window()
        z = rule_exponents(X, self.centres_, self.widths_)
        H = rule_outputs(z, self.normalized)
        Y = outputs_from_rules(H, X, self.weights_)
        E = D - Y
        sse0 = float(np.einsum("tk,tk->", E, E))
        rmse = math.sqrt(sse0 / E.size)
        if self._policy.npi_source == "window":
            mean, var = H.mean(axis=0), H.var(axis=0)
        else:
            mean, var = self._h_mean, self._h_var
        ctx = StructureContext(
            sample=int(self.n_samples_seen_),
            ngi=contribution_share(self.weights_, H, X),
            npi=pruning_index(mean, var, self.npi_reading),
            rmse=rmse,
            n_rules=self.centres_.shape[0],
            min_rules=int(self.min_rules),
            max_rules=int(self.max_rules),
            alpha=float(self.alpha),
            beta=float(self.beta),
        )
        action = self._policy.decide(ctx)
        if action is not None:
            kind, j = action
            if kind == "grow":
                self._grow(X, D, E, H, z, j)
            elif kind == "prune":
                self._prune(X, D, sse0, j)
        self._history["check_sample"].append(int(self.n_samples_seen_))
        self._history["n_rules"].append(int(self.centres_.shape[0]))

    def _grow(self, X, D, E, H, z, split) -> None:
        slopes = self.weights_[split, 1:, :] if self._linear else None
        c_new, s_new, w_new = new_neuron(
            X, D, E, H, z, self.centres_, self.widths_, split, self.normalized, slopes
        )
        C = np.vstack([self.centres_, c_new])
        S = np.vstack([self.widths_, s_new])
        W = np.concatenate([self.weights_, w_new[None]], axis=0)
        H1, _ = forward(X, C, S, W, self.normalized)
        self.weights_ = self._refit(X, H1, D, W)
        self.centres_, self.widths_ = C, S
        self._h_mean = np.append(self._h_mean, H1[:, -1].mean())
        self._h_var = np.append(self._h_var, H1[:, -1].var())
        self._policy.notify_change(int(self.n_samples_seen_))
        self._refresh_cache()

    def _prune(self, X, D, sse0, j) -> None:
        keep = np.arange(self.centres_.shape[0]) != j
        C, S, W0 = self.centres_[keep], self.widths_[keep], self.weights_[keep]
        H1, _ = forward(X, C, S, W0, self.normalized)
        W = self._refit(X, H1, D, W0)
        E1 = D - outputs_from_rules(H1, X, W)
        sse1 = float(np.einsum("tk,tk->", E1, E1))
        tol = self._policy.prune_tolerance
        if tol is not None and not (sse1 <= tol * sse0 or sse1 <= 1e-12):
            self._policy.notify_rejected(int(self.n_samples_seen_))
            return
        self.centres_, self.widths_, self.weights_ = C, S, W
        self._h_mean, self._h_var = self._h_mean[keep], self._h_var[keep]
        self._policy.notify_change(int(self.n_samples_seen_))
        self._refresh_cache()

    # ------------------------------------------------------------------ prediction
    def _predict_scaled_raw(self, X: np.ndarray) -> np.ndarray:
        out = np.empty((X.shape[0], self.n_outputs_))
        step = 16384
        for a in range(0, X.shape[0], step):
            Xs = self._x_scale.forward(X[a : a + step])
            _, Y = forward(
                Xs, self.centres_, self.widths_, self.weights_, self.normalized, fast=True
            )
            out[a : a + step] = self._y_scale.inverse(Y)
        return out

    # ------------------------------------------------------------------ river API
    def learn_one(self, x, y) -> None:
        """Learn one sample (one §7 step); no scikit-learn validation (fast path).

        Before the model exists, the first ``window`` samples are buffered; the scaling and
        initial rules are then fitted on them and they are replayed.

        Parameters
        ----------
        x : array-like, shape (n,)
        y : float or array-like, shape (m,)
        """
        x = np.asarray(x, dtype=float).reshape(-1)
        yv = np.asarray(y, dtype=float).reshape(-1)
        if not (np.isfinite(x).all() and np.isfinite(yv).all()):
            raise ValueError("learn_one got a non-finite x or y")
        if not hasattr(self, "centres_"):
            if not hasattr(self, "_warm_X"):
                self._reset()
                self._warm_X, self._warm_Y = [], []
                self._warm_y1d = np.ndim(y) == 0
            self._warm_X.append(x)
            self._warm_Y.append(yv)
            if len(self._warm_X) >= int(self.window):
                Xw, Yw = np.array(self._warm_X), np.array(self._warm_Y)
                y1d = self._warm_y1d
                del self._warm_X, self._warm_Y
                self._init_state(Xw, Yw, y1d)
                for t in range(Xw.shape[0]):
                    self._step(self._x_scale.forward(Xw[t]), self._y_scale.forward(Yw[t]))
            return
        if x.shape[0] != self.n_features_in_ or yv.shape[0] != self.n_outputs_:
            raise ValueError("learn_one: x or y has the wrong length")
        xs = (x - self._x_scale.low) / self._x_scale.span
        ys = (yv - self._y_scale.low) / self._y_scale.span
        self._step(xs, ys)

    def predict_one(self, x):
        """Predict one sample: numba kernel, no BLAS, no validation (≈ µs).

        Parameters
        ----------
        x : array-like, shape (n,)

        Returns
        -------
        ndarray, shape (m,), or float when fitted with a 1-D ``y`` [units of the targets]
        """
        if not hasattr(self, "centres_"):
            if getattr(self, "_warm_Y", None):
                mean = np.mean(self._warm_Y, axis=0)
                return float(mean[0]) if self._warm_y1d else mean
            raise self._not_fitted_error(f"{type(self).__name__}.predict_one before any learning")
        if type(x) is not np.ndarray or x.dtype != np.float64:
            x = np.asarray(x, dtype=np.float64)
        kernel = predict_one_linear_kernel if self.weights_.ndim == 3 else predict_one_kernel
        out = kernel(
            x,
            self._x_scale.low,
            self._x_scale.span,
            self.centres_,
            self._inv_w,
            self.weights_,
            self._y_scale.low,
            self._y_scale.span,
            bool(self.normalized),
            self._h,
            self._out,
        )
        return float(out[0]) if self._y_1d else out.copy()

    def kernel_args(self):
        """What :meth:`predict_one` passes its kernel: ``(linear, arrays)``, ``arrays`` =
        (x_low, x_span, centres, inv_widths, weights, y_low, y_span, normalized, h), for a
        caller that runs the same kernel in a compiled loop (the estimator's force stage);
        valid until the next fit or online update (which may replace the arrays)."""
        self._check_fitted()
        arrays = (self._x_scale.low, self._x_scale.span, self.centres_, self._inv_w,
                  self.weights_, self._y_scale.low, self._y_scale.span, bool(self.normalized),
                  self._h)  # fmt: skip
        return self.weights_.ndim == 3, arrays

    def predict_rows(self, X):
        """Every row through the per-sample kernel of :meth:`predict_one` (compiled loop).

        The estimator's batch path uses this, so a recording gives the numbers of stepping.

        Parameters
        ----------
        X : array-like, shape (N, n)

        Returns
        -------
        ndarray, shape (N, m), or (N,) when fitted with a 1-D ``y``
        """
        self._check_fitted()
        X = np.ascontiguousarray(X, dtype=np.float64)
        out = np.empty((X.shape[0], self.weights_.shape[-1]))
        kernel = predict_rows_linear_kernel if self.weights_.ndim == 3 else predict_rows_kernel
        kernel(
            X,
            self._x_scale.low,
            self._x_scale.span,
            self.centres_,
            self._inv_w,
            self.weights_,
            self._y_scale.low,
            self._y_scale.span,
            bool(self.normalized),
            np.empty(self.centres_.shape[0]),
            out,
        )
        return out[:, 0] if self._y_1d else out

    # ------------------------------------------------------------------ serialization
    def to_dict(self) -> dict:
        """JSON-safe dict of the hyper-parameters and the fitted state (``format_version``)."""
        self._check_fitted()
        params = self.get_params()
        if not isinstance(params["structure"], str):
            raise ModelFileError("only a named structure policy ('gated', ...) can be saved")
        arrays = self._state_arrays()
        return {
            "format_version": FORMAT_VERSION,
            "class": "SOFNNRegressor",  # the saved form of both classes
            "params": params,
            "meta": self._state_meta(),
            "arrays": {k: v.tolist() for k, v in arrays.items()},
        }

    def _state_arrays(self) -> dict:
        return {
            "centres": self.centres_,
            "widths": self.widths_,
            "weights": self.weights_,
            "x_low": self._x_scale.low,
            "x_span": self._x_scale.span,
            "y_low": self._y_scale.low,
            "y_span": self._y_scale.span,
            "h_mean": self._h_mean,
            "h_var": self._h_var,
            "buf_X": self._buf_X,
            "buf_Y": self._buf_Y,
        }

    def _state_meta(self) -> dict:
        return {
            "n_features_in": int(self.n_features_in_),
            "n_outputs": int(self.n_outputs_),
            "y_1d": bool(self._y_1d),
            "mu": float(self.mu_),
            "n_samples_seen": int(self.n_samples_seen_),
            "buf_len": int(self._buf_len),
            "buf_pos": int(self._buf_pos),
            "policy": self._policy.get_state(),
            "history": {k: list(v) for k, v in self._history.items()},
        }

    @classmethod
    def from_dict(cls, data: dict) -> SOFNNNetwork:
        """Rebuild a model from :meth:`to_dict`; validates version, shapes and finiteness.

        Raises
        ------
        ModelFileError
            Unknown version, missing keys, wrong shapes or non-finite values.
        """
        try:
            if data.get("format_version") != FORMAT_VERSION:
                raise ModelFileError(
                    f"unsupported SOFNN format_version {data.get('format_version')!r} "
                    f"(expected {FORMAT_VERSION})"
                )
            model = cls(**data["params"])
            arrays = {k: np.asarray(v, dtype=float) for k, v in data["arrays"].items()}
            model._load_state(arrays, data["meta"])
        except ModelFileError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"invalid SOFNN model data: {exc}") from exc
        return model

    def _load_state(self, a: dict, meta: dict) -> None:
        n, m = int(meta["n_features_in"]), int(meta["n_outputs"])
        C, S, W = a["centres"], a["widths"], a["weights"]
        if C.ndim != 2 or C.shape[1] != n or S.shape != C.shape:
            raise ModelFileError("centres/widths have inconsistent shapes")
        l = C.shape[0]
        wshape = (l, n + 1, m) if self.consequent == "linear" else (l, m)
        if W.shape != wshape or l < 1:
            raise ModelFileError("weights have an inconsistent shape")
        expect = {
            "x_low": (n,),
            "x_span": (n,),
            "y_low": (m,),
            "y_span": (m,),
            "h_mean": (l,),
            "h_var": (l,),
        }
        for key, shape in expect.items():
            if a[key].shape != shape:
                raise ModelFileError(f"{key} has shape {a[key].shape}, expected {shape}")
        T = int(self.window)
        if a["buf_X"].shape != (T, n) or a["buf_Y"].shape != (T, m):
            raise ModelFileError("window buffer has an inconsistent shape")
        for key, arr in a.items():
            if not np.all(np.isfinite(arr)):
                raise ModelFileError(f"{key} contains non-finite values")
        if np.any(S <= 0) or np.any(a["x_span"] <= 0) or np.any(a["y_span"] <= 0):
            raise ModelFileError("widths and scaling spans must be > 0")
        self._check_params()
        self._reset()
        self.n_features_in_, self.n_outputs_ = n, m
        self._y_1d = bool(meta["y_1d"])
        self._x_scale = MinMaxScaling(a["x_low"].copy(), a["x_span"].copy())
        self._y_scale = MinMaxScaling(a["y_low"].copy(), a["y_span"].copy())
        self.centres_, self.widths_, self.weights_ = C.copy(), S.copy(), W.copy()
        self.mu_ = float(meta["mu"])
        self.n_samples_seen_ = int(meta["n_samples_seen"])
        self._buf_X, self._buf_Y = a["buf_X"].copy(), a["buf_Y"].copy()
        self._buf_len, self._buf_pos = int(meta["buf_len"]), int(meta["buf_pos"])
        self._h_mean, self._h_var = a["h_mean"].copy(), a["h_var"].copy()
        self._h = np.empty(l)
        self._policy = make_policy(
            self.structure, self.cooldown, self.error_target, self.prune_tolerance
        )
        self._policy.set_state(meta.get("policy", {}))
        for k, v in meta.get("history", {}).items():
            if k in self._history:
                self._history[k].extend(v)
        self._refresh_cache()

    def save(self, path) -> Path:
        """Write the model as ``.json`` or ``.npz`` (arrays + a JSON header; never pickle).

        Returns
        -------
        Path
        """
        path = Path(path)
        d = self.to_dict()
        if path.suffix == ".json":
            path.write_text(json.dumps(d))
        elif path.suffix == ".npz":
            header = {k: v for k, v in d.items() if k != "arrays"}
            arrays = {k: np.asarray(v, dtype=float) for k, v in self._state_arrays().items()}
            np.savez(path, __header__=np.array(json.dumps(header)), **arrays)
        else:
            raise ModelFileError(f"model path must end in .json or .npz: {path}")
        return path

    @classmethod
    def load(cls, path) -> SOFNNNetwork:
        """Read a model written by :meth:`save` (validated; ``allow_pickle=False``)."""
        path = Path(path)
        if not path.is_file():
            raise ModelFileError(f"model file not found: {path}")
        try:
            if path.suffix == ".json":
                data = json.loads(path.read_text())
            elif path.suffix == ".npz":
                with np.load(path, allow_pickle=False) as z:
                    data = json.loads(str(z["__header__"]))
                    data["arrays"] = {k: z[k] for k in z.files if k != "__header__"}
            else:
                raise ModelFileError(f"model path must end in .json or .npz: {path}")
        except (OSError, ValueError) as exc:
            raise ModelFileError(f"cannot read model file {path}: {exc}") from exc
        return cls.from_dict(data)
