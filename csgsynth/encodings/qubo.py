"""Set cover as a QUBO (Lucas 2014, section 5.1; Friedrich et al. eq. 3).

Binaries: ``x[k]`` for every set ``k`` (chosen), and for every element ``alpha`` the
one-hot count variables ``y[alpha, m]``, ``m = 1 .. M_alpha`` (``M_alpha`` = number of
sets containing ``alpha``): "alpha is covered exactly m times". Energy::

    H = A * sum_alpha (1 - sum_m y[alpha, m])**2
      + A * sum_alpha (sum_m m * y[alpha, m] - sum_{k ∋ alpha} x[k])**2
      + B * sum_k w[k] * x[k]

Penalty rule: with ``A > B * max_k w[k]`` every ground state is a minimum-weight cover.
(An assignment that leaves ``u >= 1`` elements uncovered pays at least ``A`` per
uncovered element, and adding one set per uncovered element repairs it for at most
``B * max w`` each; an assignment whose sets cover everything but whose counts are
wrong pays at least ``A`` on top of a cover's weight.) :func:`penalty_weight` returns
``B * max w + B``, the smallest integer margin for integer weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True, eq=False)
class SetCoverQubo:
    """A set-cover BQM and the meaning of its variables.

    Attributes
    ----------
    bqm : dimod.BinaryQuadraticModel
    set_variables : tuple
        Variable label of each set, ``("x", k)``.
    count_variables : tuple
        Labels ``("y", alpha, m)``.
    penalty : float
        ``A``.
    objective_scale : float
        ``B``.
    """

    bqm: object
    set_variables: tuple
    count_variables: tuple
    penalty: float
    objective_scale: float

    def decode(self, sample) -> np.ndarray:
        """``(s,) int``: the sets a sample selects (possibly not a cover)."""
        return np.array([k for k, var in enumerate(self.set_variables) if sample[var] > 0.5], dtype=int)


def penalty_weight(weights, objective_scale: float = 1.0) -> float:
    """The constraint weight ``A`` that makes feasible optima ground states."""
    w = np.asarray(weights, dtype=float)
    if len(w) and w.min() < 0:
        raise InputError(f"set weights must be non-negative, got {w.min()}")
    return objective_scale * (float(w.max(initial=0.0)) + 1.0)


def set_cover_bqm(cover, weights, *, penalty: float | None = None, objective_scale: float = 1.0) -> SetCoverQubo:
    """Lucas' QUBO of the weighted set cover ``cover`` (sets x elements).

    Parameters
    ----------
    cover : (r, p) bool
        ``cover[k, alpha]``: set ``k`` contains element ``alpha``.
    weights : (r,) float
    penalty : float, optional
        ``A``; default :func:`penalty_weight`.
    objective_scale : float
        ``B``.
    """
    import dimod

    cover = np.asarray(cover, dtype=bool)
    weights = np.asarray(weights, dtype=float)
    r, p = cover.shape
    if weights.shape != (r,):
        raise InputError(f"weights must have shape ({r},), got {weights.shape}")
    uncoverable = np.flatnonzero(~cover.any(axis=0))
    if len(uncoverable):
        raise InputError(f"element {int(uncoverable[0])} is in no set; the cover is infeasible")
    A = penalty_weight(weights, objective_scale) if penalty is None else float(penalty)
    B = float(objective_scale)
    bqm = dimod.BinaryQuadraticModel(vartype="BINARY")
    xs = tuple(("x", k) for k in range(r))
    for k, var in enumerate(xs):
        bqm.add_variable(var, B * weights[k])
    ys = []
    for alpha in range(p):
        members = [xs[k] for k in np.flatnonzero(cover[:, alpha])]
        counts = [("y", alpha, m) for m in range(1, len(members) + 1)]
        ys.extend(counts)
        # A (1 - sum y)^2: expand with y^2 = y.
        terms = [(y, 1.0) for y in counts]
        _add_square(bqm, terms, constant=-1.0, scale=A)
        # A (sum m y - sum x)^2.
        terms = [(y, float(m)) for m, y in enumerate(counts, start=1)] + [(x, -1.0) for x in members]
        _add_square(bqm, terms, constant=0.0, scale=A)
    return SetCoverQubo(bqm, xs, tuple(ys), A, B)


def _add_square(bqm, terms, *, constant: float, scale: float) -> None:
    """Add ``scale * (constant + sum c_i v_i)**2`` for binary ``v_i`` (distinct)."""
    bqm.offset += scale * constant * constant
    for i, (u, cu) in enumerate(terms):
        bqm.add_linear(u, scale * (cu * cu + 2.0 * constant * cu))
        for v, cv in terms[i + 1 :]:
            bqm.add_quadratic(u, v, scale * 2.0 * cu * cv)


__all__ = ["SetCoverQubo", "penalty_weight", "set_cover_bqm"]
