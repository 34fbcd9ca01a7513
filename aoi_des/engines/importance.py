"""Importance sampling of failed updates: the tilted measure and its likelihood ratios.

At high ``p_th`` a failed update is rare: with ``p_th = 0.9999`` and a dozen
cycles, about one replication in 4000 sees one, so a naive sample of a few
thousand replications often has none, and its interval has zero width. The
importance estimator samples each update's failure with a larger, *tilted*
probability ``q~_i`` instead of its true ``q_i = (1 - p_i)^omega_i``
(eq. (3): every attempt fails), and weights each replication by its
likelihood ratio

    W = prod_i (q_i / q~_i)^[update i failed] ((1 - q_i) / (1 - q~_i))^[it succeeded],

so that ``E~[W X] = E[X]`` for any function ``X`` of the outcomes.

The tilt (:func:`choose_tilt`)
------------------------------
The failure probabilities of the cycles whose outcome matters (delivered by
``T``, at least one attempt) are multiplied by one factor ``c >= 1``, each
capped at :data:`MAX_TILTED`, with ``c`` chosen so that the expected number
of failed updates per replication under the tilt is ``target`` (default
:data:`DEFAULT_TARGET` = 1: about 63% of replications then see a failure).
This is the standard heuristic of rare-event importance sampling -- change
the measure so that the rare event becomes typical, by an exponential
(here: proportional) tilt of the probabilities that drive it [1, Ch. VI],
[2, Ch. 2] -- with the cap keeping every weight ``(1 - q)/(1 - q~)`` of a
success at most 2. When failures are not rare (``sum q_i >= target``) the
tilt is the identity and the estimator is the naive one.

Closed-loop policies (:class:`PolicyTilt`)
------------------------------------------
A closed-loop policy picks its cycles from the outcomes, so there is no
fixed list of cycles to tilt. Its tilt is a *rule*: every cycle it
executes has its failure probability ``q`` scaled as a plan's are,
``q~ = max(q, min(cap, c q))`` for a cycle whose outcome matters (with
attempts, delivered by ``T``, ``0 < q < cap``), ``q~ = q`` otherwise, with
the one factor ``c`` that :func:`choose_tilt` gives the cycles of the
policy's all-success run (every update succeeds: deterministic under the
mean link). Until its first failure a replication executes exactly those
cycles, so ``c`` meets the target on them; after a failure the policy's
further cycles (a retry, another order) are tilted by the same rule. The
weight of a replication is the product over the cycles it executed of
``q / q~`` (failed) or ``(1 - q) / (1 - q~)`` (succeeded): the likelihood
ratio of its path, whatever cycles the policy picked, because each
cycle's choice depends only on the outcomes before it, whose probabilities
are in the product already. So ``E~[W X] = E[X]`` again, and ``X = X0``
(the all-success total) whenever no update that matters failed, which keeps
``X0`` an exact control variate.

Random numbers: under the tilt a replication draws one uniform ``v_i`` per
executed cycle from its sensing stream (:mod:`aoi_des.engines.streams`), in
plan order: ``v_i`` is its ``i``-th sensing uniform, element ``i B + (r mod
B)`` of its block's stream, read one at a time by the SimPy engine and as
row ``i`` of the block's ``(n, B)`` draw by the vectorized one. Update ``i``
fails iff ``v_i < q~_i``. Both engines follow this rule, so they give
identical outcomes and weights.

References
----------
.. [1] S. Asmussen and P. W. Glynn, *Stochastic Simulation: Algorithms and
   Analysis*, Springer, 2007, Chapter VI (rare-event simulation).
.. [2] G. Rubino and B. Tuffin (eds.), *Rare Event Simulation using Monte
   Carlo Methods*, Wiley, 2009, Chapter 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aoi_des.errors import SimulationError
from aoi_des.model.arrays import FloatArray

__all__ = ["DEFAULT_TARGET", "MAX_TILTED", "PolicyTilt", "Tilt", "choose_tilt",
           "expected_events", "failure_probabilities", "scaled_tilt"]

#: Expected failed updates per replication under the automatic tilt.
DEFAULT_TARGET = 1.0
#: Largest tilted failure probability of one update.
MAX_TILTED = 0.5


def failure_probabilities(attempt_probability: ArrayLike, attempts: ArrayLike) -> FloatArray:
    """``q = (1 - p)^omega``: every attempt of an update fails (eq. (3)) [-].

    Computed as ``exp(omega log1p(-p))``; 1 for ``omega = 0``, 0 for ``p = 1``.
    """
    p = np.asarray(attempt_probability, dtype=float)
    w = np.asarray(attempts, dtype=float)
    with np.errstate(divide="ignore"):
        q = np.exp(w * np.log1p(-np.minimum(p, 1.0)))
    return np.asarray(np.where(w > 0, np.where(p >= 1.0, 0.0, q), 1.0), dtype=float)


@dataclass(frozen=True)
class Tilt:
    """The tilted failure probabilities of a plan's executed cycles, in plan order.

    Attributes
    ----------
    failure : ndarray, shape (n,)
        ``q_i``, the true failure probability of each executed cycle's update [-].
    tilted : ndarray, shape (n,)
        ``q~_i``, the probability it fails under the tilt [-] (``q_i`` where not tilted).
    log_lr_fail, log_lr_success : ndarray, shape (n,)
        ``log(q_i / q~_i)`` and ``log((1 - q_i) / (1 - q~_i))``: the log-weight a
        failure or a success contributes (0 where not tilted).
    target : float
        The expected number of failed updates per replication asked for.
    factor : float
        ``c``: the multiplier of the failure probabilities (1: no tilt).
    """

    failure: NDArray[np.float64]
    tilted: NDArray[np.float64]
    log_lr_fail: NDArray[np.float64]
    log_lr_success: NDArray[np.float64]
    target: float
    factor: float

    @property
    def n_cycles(self) -> int:
        """Executed cycles (one uniform each per replication)."""
        return int(self.failure.size)

    @property
    def identity(self) -> bool:
        """Whether nothing is tilted (the estimator is then the naive one)."""
        return bool(np.array_equal(self.failure, self.tilted))

    def expected_failures(self) -> float:
        """Expected failed updates per replication under the tilt (tilted cycles only)."""
        return float(np.sum(np.where(self.tilted != self.failure, self.tilted, 0.0)))

    def step(self, index: int, failure: float, relevant: bool) -> tuple[float, float, float]:
        """Cycle ``index`` of the plan: ``(q~, log(q / q~), log((1 - q) / (1 - q~)))``.

        ``failure`` and ``relevant`` are the executed cycle's own (the same as the
        plan's cycle ``index``'s: a plan is executed as planned); they are read
        from the tilt's arrays, as the vectorized engine reads them.
        """
        return (float(self.tilted[index]), float(self.log_lr_fail[index]),
                float(self.log_lr_success[index]))


@dataclass(frozen=True)
class PolicyTilt:
    """The tilt of a closed-loop policy: one factor for every cycle it executes.

    Attributes
    ----------
    path : Tilt
        The tilt of the cycles of the policy's all-success run (:func:`choose_tilt`):
        its ``factor`` scales every executed cycle (module docstring).
    cap : float
        Largest tilted probability (as for a plan).
    """

    path: Tilt
    cap: float = MAX_TILTED

    @property
    def target(self) -> float:
        """Expected failed updates per replication asked for."""
        return self.path.target

    @property
    def factor(self) -> float:
        """``c``: the multiplier of the failure probabilities (1: no tilt)."""
        return self.path.factor

    @property
    def identity(self) -> bool:
        """Whether nothing is tilted (the estimator is then the naive one)."""
        return self.path.identity

    def expected_failures(self) -> float:
        """Expected failed updates of the all-success run's cycles under the tilt."""
        return self.path.expected_failures()

    def step(self, index: int, failure: float, relevant: bool) -> tuple[float, float, float]:
        """The executed cycle's ``(q~, log(q / q~), log((1 - q) / (1 - q~)))``.

        ``failure``: its ``q``; ``relevant``: whether its outcome matters
        (attempts, delivered by ``T``). ``index`` is not used: the rule is the
        same for every cycle.
        """
        t, lf, ls = scaled_tilt(np.array([failure]), np.array([relevant]), self.factor,
                                self.cap)
        return float(t[0]), float(lf[0]), float(ls[0])


def _factor(q: NDArray[np.float64], target: float, cap: float) -> float:
    # sum_i min(cap, c q_i) is continuous and increasing in c: bisection on log c.
    if q.size == 0 or float(q.sum()) >= target:
        return 1.0
    if cap * q.size <= target:
        return cap / float(q.min())
    lo, hi = 0.0, math.log(cap / float(q.min()))
    # The sum of each step into one buffer (the same products, minima and
    # pairwise sum as np.minimum(cap, c * q).sum(), without new arrays).
    buf = np.empty_like(q)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:
            break  # the bracket is two neighbouring floats: no further step changes it
        np.multiply(q, math.exp(mid), out=buf)
        np.minimum(buf, cap, out=buf)
        if float(np.add.reduce(buf)) < target:
            lo = mid
        else:
            hi = mid
    return math.exp(hi)


def scaled_tilt(failure: ArrayLike, relevant: ArrayLike, factor: float, cap: float = MAX_TILTED
                ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The failure probabilities scaled by ``factor``, and their log-weights.

    ``q~ = max(q, min(cap, factor q))`` where the outcome matters and ``0 < q <
    cap``, ``q`` elsewhere; returns ``(q~, log(q / q~), log((1 - q) / (1 -
    q~)))``, the log-weights 0 where ``q~ = q``. The one formula of
    :func:`choose_tilt` and :class:`PolicyTilt`.
    """
    q = np.asarray(failure, dtype=float)
    rel = np.asarray(relevant, dtype=bool) & (q > 0.0) & (q < cap)
    tilted = np.where(rel, np.minimum(cap, factor * q), q)
    tilted = np.where(rel, np.maximum(tilted, q), q)
    with np.errstate(divide="ignore", invalid="ignore"):
        lf = np.where(rel, np.log(q) - np.log(tilted), 0.0)
        ls = np.where(rel, np.log1p(-q) - np.log1p(-tilted), 0.0)
    return (np.asarray(tilted, dtype=float), np.asarray(lf, dtype=float),
            np.asarray(ls, dtype=float))


def choose_tilt(failure: ArrayLike, relevant: ArrayLike, target: float = DEFAULT_TARGET,
                cap: float = MAX_TILTED) -> Tilt:
    """The proportional tilt of the module docstring.

    Parameters
    ----------
    failure : array_like, shape (n,)
        ``q_i`` of each executed cycle [-].
    relevant : array_like of bool, shape (n,)
        Cycles whose outcome matters (tilted); the others keep ``q_i``.
    target : float
        Expected failed updates per replication under the tilt, > 0.
    cap : float
        Largest tilted probability, in (0, 1).

    Returns
    -------
    Tilt
    """
    if isinstance(target, bool) or not isinstance(target, int | float) \
            or not math.isfinite(target) or target <= 0:
        raise SimulationError("tilt", target, "must be a positive number (the expected "
                              "failed updates per replication under the tilt)")
    q = np.asarray(failure, dtype=float)
    matters = np.asarray(relevant, dtype=bool) & (q > 0.0)
    # Updates that already fail with probability >= cap count towards the
    # target untilted; the others share what is left of it.
    rel = matters & (q < cap)
    rest = float(target) - float(q[matters & ~rel].sum())
    c = _factor(q[rel], rest, cap) if rest > 0.0 else 1.0
    tilted, lf, ls = scaled_tilt(q, matters, c, cap)
    return Tilt(q, tilted, lf, ls, float(target), float(c))


def expected_events(failure: ArrayLike, relevant: ArrayLike, replications: int) -> float:
    """Expected replications with at least one failed update among ``replications``.

    ``n (1 - prod_i (1 - q_i))`` over the cycles whose outcome matters
    (naive sampling: the real measure).
    """
    q = np.asarray(failure, dtype=float)[np.asarray(relevant, dtype=bool)]
    p_none = float(np.exp(np.sum(np.log1p(-np.minimum(q, 1.0 - 1e-300)))))
    return replications * (1.0 - p_none)
