"""The GP covariance of the ``sklearn`` backend (the oracle), as a scikit-learn kernel, forgetting included.

Without ``gp.time_scale`` it is ``ConstantKernel(variance) * Matern(length_scale, nu)`` on
positions ``(x, y)``. With it the inputs are ``(x, y, t)`` and the kernel is the product
of that Matern on columns 0-1 and ``Matern(time_scale, nu=0.5)`` on column 2, which is
``exp(-|t - t'| / time_scale)``: the spatio-temporal kernel of :mod:`swarmsim.forgetting`.
scikit-learn kernels act on every column, so :class:`OnColumns` applies a kernel to chosen
columns only. This module imports scikit-learn; only the oracle imports it.
"""

from __future__ import annotations

import numpy as np
from sklearn.gaussian_process.kernels import ConstantKernel, Hyperparameter, Kernel, Matern


class OnColumns(Kernel):
    """A kernel applied to some columns of the inputs only; its hyperparameters are the base
    kernel's, named ``kernel__*`` (as scikit-learn's own wrapping kernels name them)."""

    def __init__(self, kernel: Kernel, columns: tuple[int, ...]):
        self.kernel = kernel
        self.columns = columns

    def get_params(self, deep=True):
        params = {"kernel": self.kernel, "columns": self.columns}
        if deep:
            params.update(("kernel__" + k, v) for k, v in self.kernel.get_params().items())
        return params

    @property
    def hyperparameters(self):
        return [Hyperparameter("kernel__" + h.name, h.value_type, h.bounds, h.n_elements)
                for h in self.kernel.hyperparameters]

    @property
    def theta(self):
        return self.kernel.theta

    @theta.setter
    def theta(self, theta):
        self.kernel.theta = theta

    @property
    def bounds(self):
        return self.kernel.bounds

    def _take(self, X):
        return None if X is None else np.asarray(X)[:, list(self.columns)]

    def __call__(self, X, Y=None, eval_gradient=False):
        return self.kernel(self._take(X), self._take(Y), eval_gradient=eval_gradient)

    def diag(self, X):
        return self.kernel.diag(self._take(X))

    def is_stationary(self):
        return self.kernel.is_stationary()

    @property
    def requires_vector_input(self):
        return True

    def __eq__(self, other):
        return (type(self) is type(other) and self.kernel == other.kernel
                and tuple(self.columns) == tuple(other.columns))

    def __repr__(self):
        return f"{self.kernel!r} on columns {tuple(self.columns)}"


def oracle_covariance(cfg) -> Kernel:
    """The fixed-hyperparameter covariance (a scikit-learn kernel) of the ``gp`` config ``cfg`` (see the module docstring)."""
    space = Matern(length_scale=cfg.length_scale, length_scale_bounds="fixed", nu=cfg.nu)
    scale = ConstantKernel(cfg.variance, constant_value_bounds="fixed")
    if cfg.time_scale is None:
        return scale * space
    decay = Matern(length_scale=cfg.time_scale, length_scale_bounds="fixed", nu=0.5)
    return scale * OnColumns(space, (0, 1)) * OnColumns(decay, (2,))
