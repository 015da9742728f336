"""Predictions for a planner: many candidate command sequences flown from the task's own rows.

A model-predictive controller asks, at every control step, "what would the next H steps
earn if the device were commanded this way?" for many candidate sequences. The answer must
come from the task's own dynamics — the self-powered store, the actuator lag, the energy
ledger, the reward and its terminal cost — or the controller would be judged on a model the
env does not fly. :func:`sequence_returns` therefore copies each row's packed workspace
(:data:`~nes_env.tasks.step.WORKSPACE`, exactly what the env holds) and runs the same
compiled control interval and reward every env runs (:func:`~nes_env.tasks.step.
step_reward`: :func:`~nes_env.tasks.step.step_one` without the observation and the energy
terms, which a return does not read), all candidates of all rows in one parallel call.

What a causal planner does not know is the future disturbance: it passes the gust velocity
w_g now, held over the horizon (persistence; zero in calm air, where the prediction is
exact). A clairvoyant one (the per-episode optimum) passes the disturbance's own half-step
samples, and its prediction is then the env's episode bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..compiled import kernel
from ..threads import threads_for
from .config import CONST
from .step import WORKSPACE, control_step_gust, step_one, step_reward, step_reward_pair

__all__ = ["fly_sequences", "sequence_returns"]

_SUB = CONST.at.substeps


@kernel(parallel=True)
def _returns(WS, steps, const, gusts, actions, returns, ended):
    """gusts (n, G): G = 0 calm air, G = 1 the value held, else the half-step samples.
    Candidates 2m and 2m + 1 (of all rows, row-major) are flown side by side
    (:func:`~nes_env.tasks.step.step_reward_pair`: the same numbers as each alone); when
    one ends, the other goes on alone."""
    n, K, H = actions.shape[0], actions.shape[1], actions.shape[2]
    total_candidates = n * K
    for m in prange((total_candidates + 1) // 2):
        a, b = 2 * m, 2 * m + 1
        if b >= total_candidates:
            returns[a // K, a % K], ended[a // K, a % K] = _candidate(
                WS, steps, const, gusts, actions, a // K, a % K, WS[a // K].copy(), 0, 0.0,
                _held_gusts(gusts, a // K, const))
            continue
        ia, ka, ib, kb = a // K, a % K, b // K, b % K
        wa, wb = WS[ia].copy(), WS[ib].copy()
        held_a, held_b = _held_gusts(gusts, ia, const), _held_gusts(gusts, ib, const)
        total_a = total_b = 0.0
        t = 0
        st_a = st_b = 0
        while t < H:
            r_a, st_a, r_b, st_b = step_reward_pair(
                wa, const, _horizon_gust(gusts, ia, t, const, held_a), actions[ia, ka, t],
                steps[ia] + t + 1, wb, const, _horizon_gust(gusts, ib, t, const, held_b),
                actions[ib, kb, t], steps[ib] + t + 1)
            total_a += r_a
            total_b += r_b
            t += 1
            if st_a != 0 or st_b != 0:
                break
        if st_a != 0:
            returns[ia, ka], ended[ia, ka] = total_a, t
        else:
            returns[ia, ka], ended[ia, ka] = _candidate(WS, steps, const, gusts, actions, ia,
                                                        ka, wa, t, total_a, held_a)
        if st_b != 0:
            returns[ib, kb], ended[ib, kb] = total_b, t
        else:
            returns[ib, kb], ended[ib, kb] = _candidate(WS, steps, const, gusts, actions, ib,
                                                        kb, wb, t, total_b, held_b)


@kernel
def _held_gusts(gusts, i, const):
    """Row ``i``'s gust samples of a step when the value now is held over the horizon
    (gusts of one column), else none: made once a candidate (a kernel of its own: numba's
    allocation helpers are not to inherit inlining, nes_env/compiled.py)."""
    if gusts.shape[1] == 1:
        return np.full(2 * int(const[_SUB]) + 1, gusts[i, 0])
    return gusts[i, :0]


@kernel(inline=True)
def _horizon_gust(gusts, i, t, const, held):
    """Row ``i``'s half-step gust samples of horizon step ``t`` (from 0): the
    disturbance's own samples where given, else ``held`` (:func:`_held_gusts`)."""
    if gusts.shape[1] > 1:
        return control_step_gust(gusts[i], t + 1, const)
    return held


@kernel(inline=True)
def _candidate(WS, steps, const, gusts, actions, i, k, ws, first, total, held):
    """Candidate ``k`` of row ``i`` flown alone on ``ws`` from horizon step ``first``
    (``total``: its return so far) to its horizon or its end (``held``:
    :func:`_held_gusts`). Returns (return, steps)."""
    H = actions.shape[2]
    for t in range(first, H):
        r, status = step_reward(ws, actions[i, k, t], steps[i] + t + 1, const,
                                _horizon_gust(gusts, i, t, const, held))
        total += r
        if status != 0:
            return total, t + 1
    return total, H


def _checked(WS, actions, dims: str) -> tuple[np.ndarray, np.ndarray]:
    """WS (n, WORKSPACE.size) and actions (n, *dims) in [-1, 1] as float64, or one line."""
    WS = np.ascontiguousarray(WS, dtype=np.float64)
    if WS.ndim != 2 or WS.shape[1] != WORKSPACE.size:
        raise ValueError(f"WS is invalid: its shape {WS.shape}: valid (n, {WORKSPACE.size})")
    actions = np.ascontiguousarray(actions, dtype=np.float64)
    if actions.ndim != 2 + dims.count(",") or actions.shape[0] != WS.shape[0]:
        raise ValueError(f"actions is invalid: its shape {actions.shape}: valid "
                         f"({WS.shape[0]}, {dims})")
    if not (np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)):
        raise ValueError("actions is invalid: valid finite values in [-1, 1]")
    return WS, actions


def sequence_returns(WS: np.ndarray, steps: np.ndarray, const: np.ndarray,
                     actions: np.ndarray, gust_now: np.ndarray | None = None,
                     gusts: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The return of each candidate command sequence from each row, flown by the task's step.

    ``WS`` (n, WORKSPACE.size): the rows as they are now (not changed); ``steps`` (n,):
    control steps each row has taken (the terminal cost counts from there); ``const``: the
    task's constants; ``actions`` (n, K, H, k): K candidate sequences of H normalised
    actions in [-1, 1] per row; ``gust_now`` (n,) [m/s]: w_g now, held over the horizon
    (None: calm air) — or ``gusts`` (n, 2 n_sub H + 1): the disturbance's own half-step
    samples from now on (clairvoyant). Returns
    (returns (n, K): the summed rewards, a failure's terminal cost included; ended (n, K):
    the step at which a candidate ended, H if it did not).
    """
    WS, actions = _checked(WS, actions, "K, H, k")
    n, K, H = actions.shape[:3]
    if gusts is not None:
        w = np.ascontiguousarray(gusts, dtype=np.float64)
        need = 2 * int(const[_SUB]) * H + 1
        if w.shape != (n, need):
            raise ValueError(f"gusts is invalid: its shape {w.shape}: valid ({n}, {need})")
    elif gust_now is not None:
        w = np.ascontiguousarray(gust_now, dtype=np.float64)
        if w.shape != (n,):
            raise ValueError(f"gust_now is invalid: its shape {w.shape}: valid ({n},)")
        w = w.reshape(n, 1)
    else:
        w = np.zeros((n, 0))
    returns = np.zeros((n, K))
    ended = np.zeros((n, K), dtype=np.int64)
    threads_for(n * K, H * int(const[_SUB]))
    _returns(WS, np.asarray(steps, dtype=np.int64), const, w, actions, returns, ended)
    return returns, ended


@kernel(parallel=True)
def _fly(WS, steps, const, gusts, n_obs, actions, out, rewards, status, taken):
    n, N = actions.shape[0], actions.shape[1]
    for i in prange(n):
        ws = WS[i].copy()
        obs = np.empty(n_obs)
        out[i, 0] = ws
        taken[i] = N
        status[i] = 0
        for t in range(N):
            rewards[i, t], st = step_one(ws, actions[i, t], steps[i] + t + 1, const,
                                         control_step_gust(gusts[i], t + 1, const), obs)
            out[i, t + 1] = ws
            if st != 0:
                status[i] = st
                taken[i] = t + 1
                for r in range(t + 2, N + 1):
                    out[i, r] = ws
                break


def fly_sequences(WS: np.ndarray, steps: np.ndarray, const: np.ndarray, actions: np.ndarray,
                  n_obs: int, gusts: np.ndarray | None = None):
    """Each row flown through its own command sequence, keeping every workspace.

    ``actions`` (n, N, k) in [-1, 1]; ``gusts`` (n, 2 n_sub N + 1) half-step samples or None
    (calm air). Returns (workspaces (n, N + 1, WORKSPACE.size): row 0 the start, rows after
    an end repeat it; rewards (n, N), zero after an end; status (n,); steps taken (n,))."""
    WS, actions = _checked(WS, actions, "N, k")
    n, N = actions.shape[:2]
    w = np.zeros((n, 0)) if gusts is None else np.ascontiguousarray(gusts, dtype=np.float64)
    if gusts is not None and w.shape != (n, 2 * int(const[_SUB]) * N + 1):
        raise ValueError(f"gusts is invalid: its shape {w.shape}: valid "
                         f"({n}, {2 * int(const[_SUB]) * N + 1})")
    out = np.zeros((n, N + 1, WS.shape[1]))
    rewards = np.zeros((n, N))
    status = np.zeros(n, dtype=np.int64)
    taken = np.zeros(n, dtype=np.int64)
    threads_for(n, N * int(const[_SUB]))
    _fly(WS, np.asarray(steps, dtype=np.int64), const, w, n_obs, actions, out, rewards,
         status, taken)
    return out, rewards, status, taken
