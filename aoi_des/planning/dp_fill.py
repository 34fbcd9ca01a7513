"""Filling the DP's cells: the recursion (18) slot by slot, and in blocks.

:class:`DpTables` holds the DP's model in slots and the cells being
filled; :func:`fill_slotwise` is the recursion one instant at a time (the
reference), :func:`fill_blocked` the same cells, values and choices over
blocks of instants shorter than the shortest cycle (what
:mod:`aoi_des.planning.dp` runs). A test checks that the two agree on every
cell.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", Section V: eq. (18).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario
    from aoi_des.planning.dp import DpModel

__all__ = ["BLOCK_ELEMENTS", "DpTables", "fill_blocked", "fill_slotwise"]


@dataclass
class DpTables:
    """The DP's arrays: the model in slots, and the cells being filled.

    ``V[t, m]`` best total reward [slots^2]; ``back_task`` the task of the
    cycle ending at the cell (-1 idle, -2 unreachable), ``back_t``,
    ``back_c`` the predecessor cell. The task states along the best paths
    (``E[G_n]`` or the last ``g_n``) [slot] live in the fills.
    """

    T: int
    N: int
    M: int
    pairwise: bool
    exact: bool
    g0: np.ndarray
    ok: np.ndarray
    tau: np.ndarray
    Ts: np.ndarray
    P: np.ndarray
    ftau: np.ndarray
    fTs: np.ndarray
    fP: np.ndarray
    V: np.ndarray
    back_task: np.ndarray
    back_t: np.ndarray
    back_c: np.ndarray

    @classmethod
    def of(cls, scenario: Scenario, model: DpModel, reward: str, horizon: int | None = None,
           initial_state: np.ndarray | None = None) -> DpTables:
        T = scenario.horizon_slots if horizon is None else int(horizon)
        N = scenario.n_tasks
        M = model.duration.shape[0]
        g0 = np.full(N, -float(scenario.timing.initial_age_slots)) if initial_state is None \
            else np.asarray(initial_state, dtype=float)
        ok = np.isfinite(model.duration)
        f_ok = np.isfinite(model.first_duration)
        return cls(
            T=T, N=N, M=M, pairwise=model.kind == "pairwise", exact=reward == "exact", g0=g0,
            ok=ok,
            tau=np.where(ok, model.duration, T + 1).astype(np.int64),
            Ts=np.where(ok, model.generation_offset, 0.0),
            P=model.probability,
            ftau=np.where(f_ok, model.first_duration, -1).astype(np.int64),
            fTs=np.where(f_ok, model.first_generation_offset, 0.0),
            fP=model.first_probability,
            V=np.full((T + 1, M), -np.inf),
            back_task=np.full((T + 1, M), -2, dtype=np.int64),
            back_t=np.zeros((T + 1, M), dtype=np.int64),
            back_c=np.zeros((T + 1, M), dtype=np.int64),
        )

    def updated_state(self, g_prev: np.ndarray, p: np.ndarray, g: np.ndarray) -> np.ndarray:
        """A task's state after its update of probability ``p`` generated at ``g``."""
        return p * g + (1 - p) * g_prev if self.exact else g


def fill_slotwise(d: DpTables) -> None:
    """The DP recursion one instant at a time (reference for :func:`fill_blocked`).

    The body follows the recursion's branches in order (cycle candidates,
    the first cycle, the idle branch, the new cells' states) and is kept in
    one piece so that it reads as the recursion; it exists to check the
    blocked fill.
    """
    T, N, M = d.T, d.N, d.M
    state = np.full((T + 1, M, N), d.g0)  # the task states of every cell (t, m)
    mm, nn = np.meshgrid(np.arange(M), np.arange(N), indexing="ij")
    classes = np.arange(M)
    started = False
    for t in range(1, T + 1):
        first = d.ftau == t
        if not (started or first.any()):
            continue
        started = True
        # Candidates (m, n): a cycle of n started at u = t - tau[m, n] in class m.
        u = t - d.tau
        valid = d.ok & (u >= 1)
        uu = np.where(valid, u, 0)
        prev = state[uu, mm, nn]
        cand = np.where(valid, d.V[uu, mm] + d.P * (uu + d.Ts - prev) * (T - t + 1), -np.inf)
        if d.pairwise:
            # A cycle of task n always lands in class n: reduce over the origin m.
            from_c = np.argmax(cand, axis=0)  # (N,)
            val, task = cand[from_c, np.arange(N)], np.arange(N)
        else:
            # One class: reduce over every (m = 0, n).
            n_best = int(np.argmax(cand[0]))
            val, from_c, task = np.array([cand[0, n_best]]), np.array([0]), np.array([n_best])
        from_t = uu[from_c, task]
        # The first cycle, from the UAV's start (instant 0).
        fval = np.where(first, d.fP * (d.fTs - d.g0) * (T - t + 1), -np.inf)
        if d.pairwise:
            fv, ftask = fval, np.arange(N)
        else:
            k = int(np.argmax(fval))
            fv, ftask = fval[[k]], np.array([k])
        use_first = fv > val
        val = np.where(use_first, fv, val)
        task = np.where(use_first, ftask, task)
        from_t = np.where(use_first, 0, from_t)
        from_c = np.where(use_first, -1, from_c)
        # The idle branch: wait one slot in the same class.
        idle = (d.V[t - 1] > val) if t >= 2 else np.zeros(M, dtype=bool)
        val = np.where(idle, d.V[t - 1], val)
        task = np.where(idle, -1, task)
        from_t = np.where(idle, t - 1, from_t)
        from_c = np.where(idle, classes, from_c)
        reach = np.isfinite(val)
        if not reach.any():
            continue
        d.V[t] = val
        d.back_task[t] = np.where(reach, task, -2)
        d.back_t[t] = from_t
        d.back_c[t] = from_c
        src = np.maximum(from_c, 0)
        state[t] = np.where((from_c >= 0)[:, None], state[from_t, src], d.g0)
        moved = reach & (task >= 0)
        if moved.any():
            c_idx = np.flatnonzero(moved)
            n_idx = task[c_idx]
            fc = from_c[c_idx]
            is_first = fc < 0
            fc0 = np.maximum(fc, 0)
            p_n = np.where(is_first, d.fP[n_idx], d.P[fc0, n_idx])
            g = np.where(is_first, d.fTs[n_idx], from_t[c_idx] + d.Ts[fc0, n_idx])
            e = np.where(is_first, d.g0[n_idx], state[from_t[c_idx], fc0, n_idx])
            state[t, c_idx, n_idx] = d.updated_state(e, p_n, g)


#: Bound on the elements of one block's candidate arrays (M x N x block length):
#: longer blocks are cut, so the working set stays in the cache.
BLOCK_ELEMENTS = 1 << 18


@dataclass
class _BlockIndex:
    """What the candidates of every block share, laid out (M, N, L).

    Candidate (m, n) ending at instant ``b0 + l`` started at ``u = b0 +
    lag[m, n, l]`` (``lag = l - tau``). The values ``V[u, m]`` are read from
    ``VT`` (the values by class, ``VT[m, u]``) and the task-``n`` states from
    the window ``S[m, n, u - base]``: for a pair (m, n), the ``L`` instants
    of a block are ``L`` consecutive elements of both, so a block's
    candidates are gathered as M x N contiguous runs (through sliding-window
    views) instead of element by element. Pairs that cannot deliver are
    indexed as if they lasted ``tau_min`` (in range; their values are
    masked). ``VT`` and ``S`` have ``length`` spare instants at their end,
    so that the runs of a block cut short by the horizon stay in range.
    """

    tau: np.ndarray
    lag: np.ndarray
    lag_Ts: np.ndarray
    P: np.ndarray
    ok: np.ndarray
    all_ok: bool
    always_valid_from: int
    classes: np.ndarray
    tasks: np.ndarray
    VT: np.ndarray
    VT_runs: np.ndarray
    S_runs: np.ndarray
    buffer: np.ndarray

    @classmethod
    def of(cls, d: DpTables, length: int, S: np.ndarray, tau_min: int) -> _BlockIndex:
        M, N = d.M, d.N
        tau = np.where(d.ok, d.tau, tau_min)
        lag = np.arange(length)[None, None, :] - tau[:, :, None]      # (M, N, L)
        start = int(d.tau[d.ok].max()) + 1 if d.ok.any() else d.T + 1
        VT = np.full((M, d.T + 1 + length), -np.inf)
        win = np.lib.stride_tricks.sliding_window_view
        return cls(tau, lag, lag + d.Ts[:, :, None], d.P[:, :, None], d.ok[:, :, None],
                   bool(d.ok.all()), start, np.arange(M)[:, None], np.arange(N)[None, :], VT,
                   win(VT, length, axis=1), win(S, length, axis=2), np.empty(lag.shape))


def _candidate_values(d: DpTables, S: np.ndarray, base: int, b0: int, L: int, ix: _BlockIndex
                      ) -> np.ndarray:
    """``V[u, m] + P (u + Ts - state) (T - t + 1)`` of every candidate, shape (M, N, L).

    The arithmetic of :func:`fill_slotwise`, operation for operation (the
    instants are integers, so ``(lag + Ts) + b0`` is ``u + Ts`` exactly);
    ``-inf`` where the cycle would start before instant 1 or cannot deliver.
    """
    N = d.N
    W = S.shape[2]
    w = (d.T - (b0 + np.arange(L)) + 1).astype(float)
    if b0 < ix.always_valid_from:
        u = ix.lag[..., :L] + b0
        valid = ix.ok & (u >= 1)
        uu = np.where(valid, u, 0)
        rows = np.where(valid, u - base, 0)  # invalid ones read row 0: masked below
        prev = S.reshape(-1).take((ix.classes[:, :, None] * N + ix.tasks[:, :, None]) * W
                                  + rows)
        cand = (ix.VT.reshape(-1).take(uu + ix.classes[:, :, None] * ix.VT.shape[1])
                + ix.P * (uu + d.Ts[:, :, None] - prev) * w)
        return np.where(valid, cand, -np.inf)
    u0 = b0 - ix.tau                                              # (M, N), >= 1 here
    vg = ix.VT_runs[ix.classes, u0, :L]
    x = ix.S_runs[ix.classes, ix.tasks, u0 - base, :L]
    y = np.add(ix.lag_Ts[..., :L], b0, out=ix.buffer[..., :L])
    np.subtract(y, x, out=x)
    np.multiply(ix.P, x, out=x)
    np.multiply(x, w, out=x)
    np.add(vg, x, out=x)
    return x if ix.all_ok else np.where(ix.ok[..., :1], x, -np.inf)


def _best_origin(cand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(max, argmax)`` over the first axis of ``cand`` (M, N, L), the first of equals.

    A running maximum over the M origin classes on (N, L) slices: the
    values and indices of ``np.argmax(cand, axis=0)`` (no candidate is NaN:
    a value is finite or ``-inf``), without the transposed copy argmax
    makes of an array reduced over its first axis.
    """
    best = cand[0].copy()
    arg = np.zeros(best.shape, dtype=np.int64)
    better = np.empty(best.shape, dtype=bool)
    for m in range(1, cand.shape[0]):
        np.greater(cand[m], best, out=better)
        np.copyto(best, cand[m], where=better)
        np.copyto(arg, m, where=better)
    return best, arg


def _block_candidates(d: DpTables, S: np.ndarray, base: int, t: np.ndarray, ix: _BlockIndex
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Best cycle ending at each instant of the block ``t``, per class.

    Returns ``(best, task, from_c, from_t)`` of shape (L, M): the reward of
    the best cycle (or first cycle) ending at ``t`` in each class, its task,
    its origin class (-1: the first cycle) and its start instant (not
    meaningful where ``best`` is ``-inf``). Ties go to the first origin
    class or task, as in :func:`fill_slotwise`.
    """
    T, N = d.T, d.N
    L = len(t)
    cand = _candidate_values(d, S, base, int(t[0]), L, ix)      # (M, N, L)
    fval = np.where(d.ftau[None, :] == t[:, None], d.fP[None] * (d.fTs[None] - d.g0)
                    * (T - t + 1)[:, None], -np.inf)        # (L, N)
    if d.pairwise:
        best_nl, from_c_nl = _best_origin(cand)             # (N, L)
        best, from_c = best_nl.T, from_c_nl.T               # (L, N)
        task = np.broadcast_to(np.arange(N), (L, N)).copy()
        from_t = t[:, None] - d.tau[from_c, np.arange(N)[None, :]]
        use_first = fval > best
        best = np.where(use_first, fval, best)
    else:
        flat = cand[0]                                      # (N, L)
        n_best = np.argmax(flat, axis=0)
        best = flat[n_best, np.arange(L)][:, None]
        task = n_best[:, None].copy()
        from_c = np.zeros((L, 1), dtype=np.int64)
        from_t = (t - d.tau[0, n_best])[:, None]
        k = np.argmax(fval, axis=1)
        fv = fval[np.arange(L), k][:, None]
        use_first = fv > best
        best = np.where(use_first, fv, best)
        task = np.where(use_first, k[:, None], task)
    return (best, task, np.where(use_first, -1, from_c), np.where(use_first, 0, from_t))


def fill_blocked(d: DpTables) -> None:
    """The DP recursion over blocks of instants shorter than the shortest cycle.

    A cycle lasts at least ``tau_min`` slots, so every cycle ending in the
    block ``[b0, b0 + tau_min)`` starts before ``b0``: the candidates of the
    whole block are computed at once from final cells
    (:func:`_block_candidates`); the idle branch is then a running maximum
    within the block. Every cell's task states are kept (an idle cell's are
    its predecessor's) in a window of instants per class and task, slid
    forward so that it holds the last ``tau_max + 1`` instants before a
    block, the only ones a cell of the block can start from. Same cells,
    values and choices as :func:`fill_slotwise` (ties go to the cycle over
    the idle branch in both).
    """
    T, M, N = d.T, d.M, d.N
    tau_min = int(min(d.tau[d.ok].min() if d.ok.any() else T + 1,
                      d.ftau[d.ftau > 0].min() if (d.ftau > 0).any() else T + 1))
    tau_min = max(min(tau_min, max(1, BLOCK_ELEMENTS // (M * N))), 1)
    tau_max = int(d.tau[d.ok].max()) if d.ok.any() else 0
    length = min(tau_min, T)
    width = min(T + 1, 2 * (tau_max + tau_min) + 2)
    # S[m, n, r]: the task-n state of cell (base + r, m); `length` spare columns.
    S = np.empty((M, N, width + length))
    S[...] = d.g0[None, :, None]
    base = 0
    ix = _BlockIndex.of(d, length, S, tau_min)
    b0 = 1
    while b0 <= T:
        b1 = min(b0 + tau_min, T + 1)
        if b1 - base > width:
            keep = b0 - tau_max - 1
            S[:, :, : b0 - keep] = S[:, :, keep - base: b0 - base].copy()
            base = keep
        t = np.arange(b0, b1)
        best, task, from_c, from_t = _block_candidates(d, S, base, t, ix)
        # Idle branch: V[t] = max(V[t-1], best[t]); the cycle wins ties.
        prev_v = d.V[b0 - 1] if b0 >= 2 else np.full(M, -np.inf)
        run = np.maximum.accumulate(np.vstack([prev_v[None], best]), axis=0)
        is_new = np.isfinite(best) & (best >= run[:-1])
        if b0 == 1:
            is_new[0] = np.isfinite(best[0])
        d.V[b0:b1] = run[1:]
        ix.VT[:, b0:b1] = run[1:].T
        reach = np.isfinite(run[1:])
        d.back_task[b0:b1] = np.where(is_new, task, np.where(reach, -1, -2))
        d.back_t[b0:b1] = np.where(is_new, from_t, t[:, None] - 1)
        d.back_c[b0:b1] = np.where(is_new, from_c, np.arange(M)[None])
        _store_block_states(d, S, base, b0, is_new, task, from_c, from_t)
        b0 = b1


def _store_block_states(d: DpTables, S: np.ndarray, base: int, b0: int, is_new: np.ndarray,
                        task: np.ndarray, from_c: np.ndarray, from_t: np.ndarray) -> None:
    """States of the block's cells into the window ``S[c, :, t - base]``.

    A new cell gets its origin's states with the task updated; an idle cell
    those of the last new cell of its class in the block, or of the cell
    before the block. The block's states are assembled by instant (L + 1,
    M, N), row 0 the cell before the block, and written at once.
    """
    L, M = is_new.shape
    rows = np.empty((L + 1, M, d.N))
    rows[0] = S[:, :, b0 - 1 - base]
    li, ci = np.nonzero(is_new)
    if len(li):
        ft, fc, n = from_t[li, ci], from_c[li, ci], task[li, ci]
        first = fc < 0
        fc0 = np.maximum(fc, 0)
        src = np.where(first[:, None], d.g0, S[fc0, :, np.where(first, 0, ft - base)])
        p_n = np.where(first, d.fP[n], d.P[fc0, n])
        g = np.where(first, d.fTs[n], ft + d.Ts[fc0, n])
        k = np.arange(len(li))
        src[k, n] = d.updated_state(src[k, n], p_n, g)
        rows[1 + li, ci] = src
    last = np.maximum.accumulate(np.where(is_new, np.arange(L)[:, None], -1), axis=0)
    S[:, :, b0 - base: b0 - base + L] = rows[last + 1, np.arange(M)[None, :]].transpose(1, 2, 0)
