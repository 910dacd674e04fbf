"""Contextual and static preferential Bayesian optimisation (paper, Sec. 3, Algorithm 1).

Days form a chain: point ``x_i`` on day ``i`` and ``q_i = 1`` when day ``i`` was preferred
over day ``i - 1``, with the Bradley-Terry (logistic) likelihood

    l(J) = sum_i q_i J_i + (1 - q_i) J_{i-1} - log(exp J_i + exp J_{i-1}).

The utility lies in an RKHS ball ``||J||_H <= B``. By the representer theorem the two problems
of the paper become finite-dimensional (``K`` is the kernel matrix of the visited points):

* the maximum-likelihood model, ``mle``: max l(J) s.t. ``J' K^-1 J <= B^2``;
* the optimistic improvement of a candidate ``c``, ``optimistic_improvement``:
  max ``J_c - J_{n-1}`` s.t. ``l(J) >= l_MLE - beta`` and ``[J; J_c]' K_aug^-1 [J; J_c] <= B^2``.

One file per part, to be read one at a time next to the paper's Sec. 3:

* :mod:`.algebra`: input checks, the Cholesky factor with jitter, the likelihood, the whitened
  coordinates ``J = L alpha`` both problems are solved in;
* :mod:`.fast`: the fast solvers (batched Newton on the KKT systems), with the one fallback to
  the reference where Newton fails;
* :mod:`.reference`: the problems as the paper writes them, in cvxpy (CLARABEL);
* :mod:`.tuner`: Algorithm 1, :class:`PreferenceTuner` and its :class:`PBOSettings`.

Every public name is importable from ``cpbo_lite.pbo``.
"""

from .algebra import DEFAULT_JITTER, log_likelihood
from .fast import mle, optimistic_improvement
from .reference import mle_reference, optimistic_improvement_reference
from .tuner import SQRT_BETA0, Day, PBOSettings, PreferenceTuner

__all__ = [
    "DEFAULT_JITTER",
    "SQRT_BETA0",
    "Day",
    "PBOSettings",
    "PreferenceTuner",
    "log_likelihood",
    "mle",
    "mle_reference",
    "optimistic_improvement",
    "optimistic_improvement_reference",
]
