"""Self-organizing fuzzy neural network (SOFNN) trained by improved Levenberg–Marquardt.

The learning machine of LM-MMSOFNN (Wang, Li & Feng, *Machines* 2023, Sections 3.1–3.4),
rebuilt in the design note ``docs/algorithm.md`` §3–7 (S1–S16). Shared by the friction and
force stages. See ``docs/sofnn.md``.

:class:`SOFNNNetwork` (the network, online learning and prediction, the saved form) imports
no scikit-learn or SciPy; :class:`SOFNNRegressor` (the network with the scikit-learn
estimator API) is imported on first use, with scikit-learn. :func:`predict_one_into` and
:func:`predict_one_linear_into` are the per-sample compiled kernels (Gaussian and linear
consequents) for compiled callers (the force stage's step), with the arguments of
``SOFNNNetwork.kernel_args``.
"""

from tireforce.sofnn._network import predict_one_into, predict_one_linear_into
from tireforce.sofnn._online import FORMAT_VERSION, NotFittedError, SOFNNNetwork
from tireforce.sofnn._structure import FixedPolicy, GatedPolicy, PaperPolicy

__all__ = [
    "SOFNNRegressor",
    "SOFNNNetwork",
    "FORMAT_VERSION",
    "GatedPolicy",
    "NotFittedError",
    "PaperPolicy",
    "FixedPolicy",
    "predict_one_into",
    "predict_one_linear_into",
]


def __getattr__(name: str):
    # scikit-learn (and SciPy through it) only for the estimator API: running a model
    # restores SOFNNNetwork and never needs them
    if name == "SOFNNRegressor":
        from tireforce.sofnn._regressor import SOFNNRegressor

        return SOFNNRegressor
    raise AttributeError(f"module 'tireforce.sofnn' has no attribute {name!r}")
