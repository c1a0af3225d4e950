"""The cost along the weakest directions a fit determines, against what its one-sigma predicts.

A direction the poses see only at second order (a stripe on a plane, the flange turned about
the plane's normal alone: the turns of the sensor are barely seen) has a one-sigma from the
information at the minimum that says nothing about it: the cost rises far less than the
quadratic it implies (1 per one-sigma squared) on one side or both, or less on one side and
far less than on the other, and the fit stops several of those one-sigma from the truth. Such a
direction is held, as an undetermined one is. The cost is the one the fit minimised at its end:
its own weights, its noise covariance at its state.

Units: m and rad; directions over the freed parameters (``Problem.free`` order, physical
units), one-sigmas compared in metre-equivalent units (``characteristic_lengths``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cellcal import gls
from cellcal.linearization import linearize
from cellcal.local_fit import (LocalFit, characteristic_lengths, first_guess_std,
                               held_at_first_guess, local_fit)
from cellcal.model import Batch, Problem, State, retract
from cellcal.observability import STD_LIMIT_M, analyse, complement

PROBE_FLOOR_M = 0.001     # directions known better than this (metre-equivalent) are not probed
PROBE_FLOOR_HELD_M = 1e-4  # ... or than this, beside a held direction (whose curve it may follow)
PROBE_SIGMAS = 3.0        # each probed this many one-sigma to either side ...
FLAT_SHARE = 0.5          # ... where a cost rise below this share of the quadratic's is flat,
SKEW_BELOW = 2.0 / 3.0    # or below this share of it and ...
SKEW_SHARE = 0.5          # ... below this share of the other side's (skewed: no quadratic)
NOT_LOWER = -1.0          # a probe's cost below the fit's by more than this: inconclusive
PROBE_ITERATIONS = 10


def _cost(problem: Problem, batch: Batch, base, state: State, dinv: np.ndarray, noise) -> float:
    """The weighted cost at ``state`` with fixed per-point weights ``dinv`` under ``noise``'s
    covariance at the linearisation ``base`` (what its information is the curvature of: a
    covariance that grows with the lever arm would otherwise flatten the cost by itself)."""
    trial = linearize(problem, batch, state, jacobian=False) if state is not None else None
    return gls.weighted_cost(base.cost_grams(dinv, trial=trial), noise)


def _information(problem: Problem, batch: Batch, fit: LocalFit):
    """(lengths, per-point weights, linearisation, normal equations) of ``fit`` at its state,
    with its own weights and noise."""
    L = characteristic_lengths(problem, batch, fit.state)
    dinv = gls.dinv(batch.mask, fit.weights, fit.noise)
    lin = fit.linearization(problem, batch)
    return L, dinv, lin, gls.normal_equations(lin.grams(dinv), problem.n_params, fit.noise)


def flat_directions(problem: Problem, batch: Batch, fit: LocalFit) -> np.ndarray:
    """(P, k) unit directions (physical units) among those ``fit`` determines to worse than
    ``PROBE_FLOOR_M`` (``PROBE_FLOOR_HELD_M`` when it holds some) along which the cost, the
    others refitted with it held, rises at ``PROBE_SIGMAS`` one-sigma to either side by less
    than ``FLAT_SHARE`` of the quadratic's, or on one side by less than ``SKEW_BELOW`` of it and
    ``SKEW_SHARE`` of the other side's."""
    return _probed(problem, batch, fit)[0]


def _probed(problem: Problem, batch: Batch, fit: LocalFit):
    """(``flat_directions``, and ``_information``'s lengths and normal equations when any
    direction was probed, else None)."""
    P = problem.n_params
    N = fit.obs.null_space
    if not N.shape[1]:
        # nothing held: the fit's covariance is the information's inverse, and says at once
        # whether any direction is weak enough to be probed
        L = characteristic_lengths(problem, batch, fit.state)
        if np.linalg.eigvalsh(fit.obs.covariance * np.outer(L, L))[-1] <= PROBE_FLOOR_M ** 2:
            return np.zeros((P, 0)), None
    L, dinv, lin, ne = _information(problem, batch, fit)
    # the fit moved in B0 (the complement of what it holds); there, the information A and the
    # metre-equivalent metric M give the one-sigma of each direction (A u = lam M u)
    B0 = fit.obs.observable_basis
    if not B0.shape[1]:
        return np.zeros((P, 0)), None
    M = B0.T @ (B0 * (L ** 2)[:, None])
    Ci = np.linalg.inv(np.linalg.cholesky(M))
    lam, W = np.linalg.eigh(Ci @ (B0.T @ ne.H @ B0) @ Ci.T)
    U = Ci.T @ W                                                 # u^T M u = 1
    floor = PROBE_FLOOR_HELD_M if N.shape[1] else PROBE_FLOOR_M
    base = None
    flat = []
    for k in np.argsort(lam):
        if lam[k] <= 0 or 1.0 / np.sqrt(lam[k]) <= floor:
            break
        sigma_m = 1.0 / np.sqrt(lam[k])
        v = B0 @ U[:, k]                        # physical units, one metre-equivalent long
        # the others are refitted where the quadratic says they gain nothing: the rest of B0,
        # M-orthogonal to u (the fit's other directions)
        rest = B0 @ complement((M @ U[:, k])[:, None], B0.shape[1])
        hold = analyse(ne.H, problem, L, None, held=complement(rest, P))
        if base is None:
            base = _cost(problem, batch, lin, None, dinv, fit.noise)
        rises = []
        for side in (1.0, -1.0):
            step = np.zeros(len(problem.all_names))
            step[problem.free] = side * PROBE_SIGMAS * sigma_m * v
            probe = local_fit(problem, batch, retract(problem, fit.state, step), fit.noise,
                              False, max_iter=PROBE_ITERATIONS, loss0="tukey", hold=hold)
            rises.append(_cost(problem, batch, lin, probe.state, dinv, fit.noise) - base)
        # (a probe that finds the cost lower than the fit's says the fit is no minimum of the
        # weights it ended with, not that the cost is flat: a fit kept where its polish ran on)
        low, high = min(rises), max(rises)
        quadratic = PROBE_SIGMAS ** 2
        if low >= NOT_LOWER and (low < FLAT_SHARE * quadratic or (
                low < SKEW_BELOW * quadratic and low < SKEW_SHARE * high)):
            flat.append(v / np.linalg.norm(v))
    return (np.array(flat).T if flat else np.zeros((P, 0))), (L, ne)


def hold_flat_directions(problem: Problem, batch: Batch, fit: LocalFit,
                         state0: State) -> LocalFit:
    """``fit`` with its flat directions (``flat_directions``) held: moved back to where the
    first guess ``state0`` puts them and their neighbours given the first guess's one-sigma
    along them, as for an undetermined direction (``held_at_first_guess``); ``fit`` itself
    when there is none."""
    flat, information = _probed(problem, batch, fit)
    if not flat.shape[1]:
        return fit
    L, ne = information
    obs = analyse(ne.H, problem, L, STD_LIMIT_M, guess_std=first_guess_std(problem),
                  held=np.column_stack([fit.obs.null_space, flat]))
    return held_at_first_guess(problem, batch, replace(fit, obs=obs), state0)
