"""`SOFNNRegressor`: the self-organizing fuzzy neural network with improved LM training.

Design note §3–7 (S1–S16). One network with two faces:

- river: ``learn_one(x, y)`` / ``predict_one(x)`` and the saved form, in
  :class:`~tireforce.sofnn.SOFNNNetwork` (``_online.py``; no scikit-learn, so running a
  trained model never imports it);
- scikit-learn: this class, the network plus ``fit(X, y)`` (sequential sliding-window passes
  in time order, then optional full-batch LM epochs), ``partial_fit``, validated
  ``predict``, ``get_params``/``set_params``.

Threads: ``fit``/``partial_fit`` run under ``threadpool_limits(blas_threads)`` (1 by
default; the window matrices are small, where multi-threaded BLAS only costs, design
note §12).
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted, validate_data

from tireforce.sofnn._lm import hybrid_step, lm_step
from tireforce.sofnn._online import FORMAT_VERSION, SOFNNNetwork, _blas_limit

__all__ = ["SOFNNRegressor", "FORMAT_VERSION"]


class SOFNNRegressor(RegressorMixin, BaseEstimator, SOFNNNetwork):
    """Self-organizing fuzzy neural network regressor (LM-MMSOFNN building block).

    :class:`~tireforce.sofnn.SOFNNNetwork` (its parameters, attributes and online API)
    with the scikit-learn estimator API: ``fit``, ``partial_fit``, validated ``predict``,
    ``get_params`` / ``set_params``, ``score``. Saved as the network is, and
    :meth:`from_dict` / :meth:`load` on this class give a regressor.

    Parameters
    ----------
    **params
        The hyper-parameters of :class:`~tireforce.sofnn.SOFNNNetwork` (same names and
        defaults).
    """

    _not_fitted_error = NotFittedError

    # ------------------------------------------------------------------ sklearn plumbing
    def _check_fitted(self) -> None:
        check_is_fitted(self, "centres_")

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        tags.non_deterministic = False
        return tags

    # ------------------------------------------------------------------ batch API
    def fit(self, X, y):
        """Train from scratch: k-means init, sequential passes, then batch LM epochs (§4.4).

        Parameters
        ----------
        X : array-like, shape (N, n)
            Inputs in time order [units of the features].
        y : array-like, shape (N,) or (N, m)
            Targets [units of the targets].

        Returns
        -------
        self
        """
        self._reset()
        X, Y, y_1d = self._validate(X, y, reset=True)
        with _blas_limit(self.blas_threads):
            self._in_limit = True
            try:
                self._init_state(X, Y, y_1d)
                # C order: a row of Xs is then one contiguous sample (the numba kernels of
                # _step get one array layout, compiled once)
                Xs = np.ascontiguousarray(self._x_scale.forward(X))
                Ys = np.ascontiguousarray(self._y_scale.forward(Y))
                for _ in range(int(self.n_passes)):
                    for t in range(Xs.shape[0]):
                        self._step(Xs[t], Ys[t])
                self._batch_epochs(Xs, Ys, int(self.batch_epochs))
            finally:
                self._in_limit = False
        return self

    def _batch_epochs(self, Xs, Ys, epochs) -> None:
        """Full-batch improved LM (chunked quasi-Hessian), no structure change."""
        settings = self._settings()
        for _ in range(epochs):
            args = (Xs, Ys, self.centres_, self.widths_, self.weights_, self.normalized, self.mu_)
            if self._hybrid():
                res = hybrid_step(*args, settings, max(float(self.ridge), 1e-12))
            else:
                res = lm_step(*args, settings)
            self.centres_, self.widths_, self.weights_ = res.centres, res.widths, res.weights
            self.mu_ = float(res.mu)
            self._history["epoch_loss"].append(res.sse_after / Ys.size)
        self._refresh_cache()

    def partial_fit(self, X, y):
        """Continue sequential learning on a batch in time order (one §7 step per row).

        The first call fits the scaling and the initial rules on this batch.

        Returns
        -------
        self
        """
        first = not hasattr(self, "centres_")
        if first:
            self._reset()
        X, Y, y_1d = self._validate(X, y, reset=first)
        with _blas_limit(self.blas_threads):
            self._in_limit = True
            try:
                if first:
                    self._init_state(X, Y, y_1d)
                Xs = np.ascontiguousarray(self._x_scale.forward(X))
                Ys = np.ascontiguousarray(self._y_scale.forward(Y))
                for t in range(Xs.shape[0]):
                    self._step(Xs[t], Ys[t])
            finally:
                self._in_limit = False
        return self

    def _validate(self, X, y, reset):
        X, y = validate_data(
            self, X, y, reset=reset, multi_output=True, y_numeric=True, dtype=np.float64
        )
        y = np.asarray(y, dtype=float)
        y_1d = y.ndim == 1
        Y = y.reshape(-1, 1) if y_1d else y
        if not reset and Y.shape[1] != self.n_outputs_:
            raise ValueError(f"y has {Y.shape[1]} outputs, the model {self.n_outputs_}")
        if not np.all(np.isfinite(Y)):
            raise ValueError("y contains NaN or infinity")
        return X, Y, y_1d

    def predict(self, X):
        """Vectorised prediction S1–S4 (chunked, BLAS expanded-square form).

        Parameters
        ----------
        X : array-like, shape (N, n)

        Returns
        -------
        ndarray, shape (N, m), or (N,) when fitted with a 1-D ``y`` [units of the targets]
        """
        check_is_fitted(self, "centres_")
        X = validate_data(self, X, reset=False, dtype=np.float64)
        out = self._predict_scaled_raw(X)
        return out[:, 0] if self._y_1d else out
