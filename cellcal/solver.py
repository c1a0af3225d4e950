"""``solve(dataset)``: the sensor pose and the reference object, estimated together.

Default method ``gls``: per-point point-to-surface residuals, analytic Jacobians, generalised
least squares with the per-pose noise model (``cellcal.gls``), Levenberg-Marquardt steps on the
manifold (``cellcal.model.retract``), Huber then Tukey IRLS weights against outliers, noise
estimated from the data when the header gives none, unobservable directions held and named
(``cellcal.observability``), and a global start when the first guess is far off
(``cellcal.starts``). Method ``roebrock2006``: the seed paper's method (``cellcal.roebrock``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cellcal import gls
from cellcal.dataset import Dataset
from cellcal.errors import SolveError
from cellcal.geometry import Pose
from cellcal.linearization import linearize
from cellcal.model import Batch, Problem, State, points_in_reference_frame, residuals, retract
from cellcal.noise import NoiseModel
from cellcal.observability import STD_LIMIT_M, Observability, analyse
from cellcal.result import SolveResult
from cellcal.roebrock import solve_roebrock
from cellcal.starts import global_candidates

METHODS = ("gls", "roebrock2006")


@dataclass
class LocalFit:
    state: State
    weights: np.ndarray
    noise: NoiseModel
    obs: Observability
    cost: float
    iterations: int
    converged: bool
    history: list[float]


def _weights(lin, batch: Batch, noise: NoiseModel, loss: str) -> np.ndarray:
    z = gls.standardized(lin.r, lin.variance(noise), batch.mask)
    return gls.robust_weights(z, batch.mask, loss)


def _reestimate(problem, batch, lin, noise: NoiseModel) -> NoiseModel:
    inliers = _weights(lin, batch, noise, "tukey") > 0
    Z1 = lin.grams(inliers.astype(float))
    return gls.estimate_noise(Z1, inliers.sum(axis=1), lin.P, noise, problem.n_params)


def _lm(problem: Problem, batch: Batch, state: State, noise: NoiseModel, estimate: bool,
        max_iter: int = 60, step_tol: float = 0.05, switch_tol: float = 0.2):
    """Levenberg-Marquardt with IRLS weights re-computed every iteration: Huber weights until
    the step falls below ``switch_tol`` one-sigma, then Tukey's (which reject gross outliers),
    converged when the step falls below ``step_tol`` one-sigma. Noise is re-estimated at the
    switch when ``estimate``. Returns (state, noise, history, iterations, converged)."""
    free = problem.free
    P = problem.n_params
    lengths = characteristic_lengths(problem, batch, state)
    obs = None
    lam = 1e-4
    loss = "huber"
    history: list[float] = []
    converged = False
    it = 0
    while it < max_iter:
        it += 1
        lin = linearize(problem, batch, state)
        d = gls.dinv(batch.mask, _weights(lin, batch, noise, loss), noise)
        ne = gls.normal_equations(lin.grams(d), P, noise)
        history.append(ne.cost)
        # what the data cannot determine is judged on unit weights (not on a far start's
        # down-weighted points) and held still while the rest is solved; it is judged again
        # once the first, Huber stage is over
        if obs is None:
            unit = gls.normal_equations(lin.grams(gls.dinv(batch.mask, batch.mask, noise)), P,
                                        noise)
            obs = analyse(unit.H, problem, lengths, STD_LIMIT_M)
        accepted = False
        for _ in range(12):
            dx = obs.damped_step(ne.H, ne.g, lam)
            dx_all = np.zeros(len(problem.all_names))
            dx_all[free] = dx
            trial = retract(problem, state, dx_all)
            c_t = gls.weighted_cost(linearize(problem, batch, trial, jacobian=False).grams(d),
                                    noise)
            if c_t <= ne.cost:
                state, accepted = trial, True
                lam = max(lam / 10.0, 1e-12)
                break
            lam *= 10.0
        # the step's length in one-sigma units (Mahalanobis): ~0 at the minimum
        ratio = float(np.sqrt(max(dx @ ne.H @ dx, 0.0))) if accepted else 0.0
        if loss == "huber" and ratio < switch_tol:
            loss, obs = "tukey", None
            if estimate:
                noise = _reestimate(problem, batch, linearize(problem, batch, state), noise)
            continue
        stalled = accepted and ne.cost - c_t <= 1e-9 * max(ne.cost, 1e-30)
        if loss == "tukey" and (ratio < step_tol or stalled):
            converged = True
            break
    return state, noise, history, it, converged


def _fit(problem, batch, state, noise, estimate, max_iter=60) -> LocalFit:
    """A local solve from ``state``, then the final noise estimate and covariance."""
    state, noise, history, iterations, conv = _lm(problem, batch, state, noise, estimate,
                                                  max_iter)
    lin = linearize(problem, batch, state)
    if estimate:
        noise = _reestimate(problem, batch, lin, noise)
    w = _weights(lin, batch, noise, "tukey")
    hard = (w > 0).astype(float)                         # inliers count fully for the cov
    ne = gls.normal_equations(lin.grams(gls.dinv(batch.mask, hard, noise)), problem.n_params,
                              noise)
    obs = analyse(ne.H, problem, characteristic_lengths(problem, batch, state), STD_LIMIT_M)
    return LocalFit(state, w, noise, obs, ne.cost, iterations, conv, history)


def characteristic_lengths(problem: Problem, batch: Batch, state: State) -> np.ndarray:
    """Metres per unit of each freed parameter: the points' typical distance from the sensor
    for its rotations, from the reference frame's origin for a plane's tilt; 1 for lengths."""
    L = np.ones(len(problem.all_names))
    rows = np.unique(np.linspace(0, len(batch.A_R) - 1, 200).round().astype(int))
    batch = batch.subset(rows, 50)
    pts = batch.p_s[batch.mask]
    L[3:6] = max(float(np.median(np.linalg.norm(pts, axis=1))), 1e-3)
    if problem.reference_kind == "plane":
        p_ref = points_in_reference_frame(batch, state.X)[batch.mask]
        L[6:8] = max(float(np.median(np.linalg.norm(p_ref, axis=1))), 1e-3)
    return L[problem.free]


def plausible(fit: LocalFit, batch: Batch, expected: NoiseModel) -> bool:
    """A local fit that explains the data about as well as the expected noise allows."""
    inl = fit.weights > 0.5
    frac = inl.sum() / max(batch.n_points, 1)
    r = residuals(batch, fit.state)
    rms = float(np.sqrt(np.mean(r[inl] ** 2))) if inl.any() else np.inf
    scale = np.hypot(expected.sensor_m, expected.robot_position_m)
    return frac >= 0.8 and rms <= 20 * scale + 2e-4


def solve(dataset: Dataset, method: str = "gls", noise: NoiseModel | None = None,
          global_start: bool | None = None) -> SolveResult:
    """Solve a dataset. ``noise`` overrides the header's; ``global_start`` None: when needed."""
    if method not in METHODS:
        raise SolveError(f"unknown method '{method}' (one of {', '.join(METHODS)})")
    header = dataset.header
    problem = Problem.from_header(header)
    batch = Batch.from_samples(header.mount, dataset.samples)
    if batch.n_points == 0:
        raise SolveError(f"{dataset.path}: no sample has any point: nothing to solve")
    if method == "roebrock2006":
        return solve_roebrock(dataset, problem, batch)
    given = noise or NoiseModel.from_header(header.noise)
    estimate = given is None
    prior = given or NoiseModel()
    state0 = State(header.initial, header.reference)
    fit = _fit(problem, batch, state0, prior, estimate)
    used_global = False
    if global_start or (global_start is None and not plausible(fit, batch, prior)):
        best = fit
        for cand in global_candidates(problem, batch, state0):
            f = _fit(problem, batch, cand, prior, estimate)
            if _robust_score(f, batch) < _robust_score(best, batch):
                best = f
        fit, used_global = best, True
    return _result(problem, batch, dataset, fit, used_global)


def _robust_score(fit: LocalFit, batch: Batch) -> float:
    """Lower is better: rms of inliers, penalised by the fraction of points rejected."""
    r = residuals(batch, fit.state)
    inl = fit.weights > 0.5
    if not inl.any():
        return np.inf
    out_frac = 1.0 - inl.sum() / max(batch.n_points, 1)
    return float(np.sqrt(np.mean(r[inl] ** 2))) * (1.0 + 20.0 * out_frac)


def _result(problem, batch, dataset, fit: LocalFit, used_global: bool) -> SolveResult:
    r = residuals(batch, fit.state)
    inl = (fit.weights > 0) & batch.mask
    vals = r[inl]
    per_pose = [np.array([]) for _ in dataset.samples]
    for k, i in enumerate(batch.pose_index):
        per_pose[i] = r[k, batch.mask[k]]
    obs = fit.obs
    converged = fit.converged and bool(np.isfinite(vals).all())
    msg = "converged" if converged else "did not converge within the iteration limit"
    return SolveResult(
        sensor_pose=fit.state.X, reference=fit.state.reference, converged=converged,
        iterations=fit.iterations,
        rms=float(np.sqrt(np.mean(vals ** 2))) if vals.size else float("nan"),
        max_abs=float(np.abs(vals).max()) if vals.size else float("nan"),
        std_position=obs.std_position, std_orientation=obs.std_orientation,
        unobservable=obs.unobservable, outliers=int((batch.mask & ~inl).sum()),
        method="gls", noise=fit.noise, history=fit.history, residuals_per_pose=per_pose,
        message=msg, covariance=obs.covariance, global_start=used_global)
