"""One local fit: Levenberg-Marquardt with IRLS weights from a start, the noise estimated at the
Huber-to-Tukey switch, the covariance and the directions held (``LocalFit``).

Units: lengths in m, rotations in rad; the parameters in ``Problem.all_names`` order, the freed
ones (``problem.free``) in the steps and covariances.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from cellcal import gls
from cellcal.candidates import inlier_rms
from cellcal.linearization import linearize
from cellcal.model import (Batch, Problem, State, local_coordinates,
                           points_in_reference_frame, retract)
from cellcal.noise import NoiseModel
from cellcal.observability import STD_LIMIT_M, Observability, analyse
from cellcal.stats import median

PLAIN_WIDEN = 1.5         # plain weights: robot error shows as per-pose offsets (heavier tails)
HOLD_INLIERS = 0.9        # a fit moved back along its held directions keeps this share of its
HOLD_RMS = 1.5            # inliers, and their rms grows at most this much
GUESS_M = 0.010           # a first guess's one-sigma along what the data leave to it ...
GUESS_RAD = np.radians(5.0)   # ... (the paper's method converges from 10 mm / 5 degrees)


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
    lin: object = None          # the linearisation at ``state`` on the batch fitted

    def linearization(self, problem: Problem, batch: Batch):
        """The fit's own linearisation when ``batch`` is the one it ran on, else a new one."""
        if self.lin is not None and self.lin.batch is batch:
            return self.lin
        return linearize(problem, batch, self.state)


def weights_at(lin, batch: Batch, noise: NoiseModel, loss: str) -> np.ndarray:
    """The IRLS weights at ``lin`` (kept on it: a fit's last weights are asked for again)."""
    kept = getattr(lin, "_weights", None)
    if kept is not None and kept[0] is noise and kept[1] == loss:
        return kept[2]
    widen = PLAIN_WIDEN if noise.plain else 1.0
    if loss == "tukey":
        w = gls.tukey_weights(lin.r, lin.variance(noise), batch.mask, widen)
    else:
        z = gls.standardized(lin.r, lin.variance(noise), batch.mask)
        w = gls.robust_weights(z / widen if widen != 1.0 else z, batch.mask, loss)
    lin._weights = (noise, loss, w)
    return w


def reestimate(problem, batch, lin, noise: NoiseModel,
               start: NoiseModel | None = None) -> NoiseModel:
    """Noise from the inliers of a fit weighted with ``noise`` (``inlier_grams``). ``start``:
    the noise model whose components are estimated, when not ``noise``'s (a plain fit's
    residuals, the per-pose model's components)."""
    Z1, counts = inlier_grams(batch, lin, noise)
    return gls.estimate_noise(Z1, counts, lin.P, noise, problem.n_params, start=start)


def inlier_grams(batch, lin, noise: NoiseModel) -> tuple[np.ndarray, np.ndarray]:
    """(the unweighted grams of the inliers per pose, inliers per pose) of a fit weighted with
    ``noise``, the inliers judged on a scale no smaller than the residuals' own robust spread
    (a start with too small a noise would otherwise keep only the best-fitting poses and
    shrink the estimate further)."""
    var = lin.variance(noise)
    z = gls.standardized(lin.r, var, batch.mask)
    med = float(median(np.abs(z[batch.mask]))) if batch.mask.any() else 0.0
    if med > 0.6745:
        z = z * (0.6745 / med)
    inliers = gls.robust_weights(z, batch.mask, "tukey") > 0
    return lin.grams(inliers.astype(float)), inliers.sum(axis=1)


def _lm(problem: Problem, batch: Batch, state: State, noise: NoiseModel, estimate: bool,
        max_iter: int = 60, step_tol: float = 0.05, switch_tol: float = 0.2,
        loss0: str = "huber", stall_rel: float = 0.0, hold: Observability | None = None):
    """Levenberg-Marquardt with IRLS weights re-computed every iteration: Huber weights until
    the step falls below ``switch_tol`` one-sigma, then Tukey's (which reject gross outliers),
    converged when the step falls below ``step_tol`` one-sigma. Noise is re-estimated at the
    switch when ``estimate``. ``hold``: the directions held still (default: judged here).
    Returns (state, noise, history, iterations, converged, the
    linearisation at state)."""
    free = problem.free
    P = problem.n_params
    lengths = characteristic_lengths(problem, batch, state)
    obs = hold
    lam = 1e-4
    loss = loss0
    history: list[float] = []
    converged = False
    it = stage_start = 0
    lin = linearize(problem, batch, state)
    while it < max_iter:
        it += 1
        d = gls.dinv(batch.mask, weights_at(lin, batch, noise, loss), noise)
        ne = gls.normal_equations(lin.grams(d), P, noise)
        history.append(ne.cost)
        # what the data cannot determine is judged on unit weights (not on a far start's
        # down-weighted points) and held still while the rest is solved; it is judged again
        # once the first, Huber stage is over
        if obs is None:
            unit = gls.normal_equations(lin.unit_grams(noise), P, noise)
            obs = analyse(unit.H, problem, lengths, STD_LIMIT_M)
        accepted = False
        for _ in range(12):
            dx = obs.damped_step(ne.H, ne.g, lam)
            length = float(np.sqrt(max(dx @ ne.H @ dx, 0.0)))   # in one-sigma units
            if length < step_tol:
                break                  # a step this short moves nothing that matters: no trial
            dx_all = np.zeros(len(problem.all_names))
            dx_all[free] = dx
            trial = retract(problem, state, dx_all)
            # the trial is linearised in full (accepted, it is the next iteration's) and judged
            # as the step was made: the same weights, this state's noise covariance
            lin_t = linearize(problem, batch, trial)
            c_t = gls.weighted_cost(lin.cost_grams(d, trial=lin_t), noise, ne.K_inv)
            if c_t <= ne.cost:
                state, lin, accepted = trial, lin_t, True
                lam = max(lam / 10.0, 1e-12)
                break
            lam *= 10.0
        # the step's length in one-sigma units (Mahalanobis): ~0 at the minimum
        ratio = length if accepted else 0.0
        if loss == "huber" and ratio < switch_tol:
            loss, obs, stage_start = "tukey", None, len(history)
            if estimate:
                noise = reestimate(problem, batch, lin, noise)
            continue
        stage = history[stage_start:]           # costs on one scale: since the last switch
        if stall_rel and len(stage) >= 4 and stage[-4] - stage[-1] <= stall_rel * abs(stage[-1]):
            break                      # a search start that crawls: its score is known enough
        stalled = accepted and ne.cost - c_t <= 1e-9 * max(ne.cost, 1e-30)
        if loss == "tukey" and (ratio < step_tol or stalled):
            converged = True
            break
    return state, noise, history, it, converged, lin


def local_fit(problem, batch, state, noise, estimate, max_iter=60, loss0="huber",
              search: bool = False, stall: bool | None = None,
              hold: Observability | None = None) -> LocalFit:
    """A local solve from ``state``, then the final noise estimate and covariance.
    ``loss0="tukey"`` skips the Huber stage (a start already at a minimum); ``search``: a
    start being compared with others (looser convergence, and ``stall``: a crawl stops it)."""
    state, noise, history, iterations, conv, lin = _lm(
        problem, batch, state, noise, estimate, max_iter, step_tol=0.5 if search else 0.05,
        loss0=loss0, stall_rel=1e-3 if (search if stall is None else stall) else 0.0, hold=hold)
    if estimate:
        noise = reestimate(problem, batch, lin, noise)
    w = weights_at(lin, batch, noise, "tukey")
    obs, cost = _observability(problem, batch, lin, state, w, noise,
                               held=None if hold is None else hold.null_space)
    return LocalFit(state, w, noise, obs, cost, iterations, conv, history, lin)


def converged_or_start(problem: Problem, batch: Batch, fit: LocalFit, start: LocalFit,
                       noise: NoiseModel, estimate: bool) -> LocalFit:
    """``fit``, or where it did not converge and its start ``start`` had, ``noise`` (estimated
    there when ``estimate``) at ``start``'s minimum on ``batch``: a fit under the per-pose model
    that keeps going runs along what the poses barely see (the covariance grows with the
    sensor's lever arm, and the cost falls as the sensor moves away: tens of millimetres in a
    few dozen steps), and where it ends is no answer."""
    if fit.converged or not start.converged:
        return fit
    return replace(local_fit(problem, batch, start.state, noise, estimate, max_iter=0,
                             loss0="tukey"), converged=True, iterations=start.iterations)


def _observability(problem, batch, lin, state, weights, noise: NoiseModel, held=None):
    """(the observability and covariance, the weighted cost) at ``lin`` with the inliers of
    ``weights`` counted fully, under ``noise``; ``held``: directions held whatever the
    information says (``analyse``)."""
    hard = (weights > 0).astype(float)
    ne = gls.normal_equations(lin.grams(gls.dinv(batch.mask, hard, noise)), problem.n_params,
                              noise)
    obs = analyse(ne.H, problem, characteristic_lengths(problem, batch, state), STD_LIMIT_M,
                  guess_std=first_guess_std(problem), held=held)
    return obs, ne.cost


def observability_at(problem, batch, fit: LocalFit, noise: NoiseModel) -> Observability:
    """``fit``'s observability and covariance under another ``noise`` (its state and inliers
    kept, and the directions it holds): the one-sigma a fit weighted with one noise model has
    when the spread is another's (approximately: the weights' information, not a sandwich)."""
    return _observability(problem, batch, fit.linearization(problem, batch), fit.state,
                          fit.weights, noise, held=fit.obs.null_space)[0]


def held_at_first_guess(problem: Problem, batch: Batch, fit: LocalFit,
                         state0: State) -> LocalFit:
    """``fit`` moved back along the directions it holds (unobservable or weak) to where the first
    guess ``state0`` puts them, the rest polished with them held: a held direction is the first
    guess's, whatever start or noise-fitting step moved it."""
    N = fit.obs.null_space                                          # (P, k), physical units
    if not N.shape[1]:
        return fit
    L = characteristic_lengths(problem, batch, fit.state)
    delta = local_coordinates(problem, fit.state, state0)[problem.free]
    a = np.linalg.lstsq(N * L[:, None], delta * L, rcond=None)[0]  # metre-equivalent metric
    step = N @ a
    if float(np.linalg.norm(step * L)) < 1e-7:
        return fit
    dx_all = np.zeros(len(problem.all_names))
    dx_all[problem.free] = step
    held = local_fit(problem, batch, retract(problem, fit.state, dx_all), fit.noise, False,
                     max_iter=8, loss0="tukey", hold=fit.obs)
    # held directions are straight lines of a curved model: far along them it may fit no
    # longer (it may fit a little worse: a weak direction had fitted noise)
    (rms_h, n_h), (rms_f, n_f) = inlier_rms(held, batch), inlier_rms(fit, batch)
    # a polish that has not stopped in its steps is running along what is barely seen
    return fit if n_h < HOLD_INLIERS * n_f or rms_h > HOLD_RMS * rms_f or not held.converged \
        else held


def first_guess_std(problem: Problem) -> np.ndarray:
    """The one-sigma of a first guess per freed parameter: ``GUESS_M`` for lengths,
    ``GUESS_RAD`` for rotations and a plane's tilts (a drawing's tool frame, as the paper's
    method converges from)."""
    angle = np.zeros(len(problem.all_names), dtype=bool)
    angle[3:6] = True
    if problem.reference_kind == "plane":
        angle[6:8] = True
    return np.where(angle, GUESS_RAD, GUESS_M)[problem.free]


def characteristic_lengths(problem: Problem, batch: Batch, state: State) -> np.ndarray:
    """Metres per unit of each freed parameter: the points' typical distance from the sensor
    for its rotations, from the reference frame's origin for a plane's tilt; 1 for lengths."""
    L = np.ones(len(problem.all_names))
    batch, L[3:6] = batch.length_sample()
    if problem.reference_kind == "plane":
        p_ref = points_in_reference_frame(batch, state.X)[batch.mask]
        L[6:8] = max(float(median(np.linalg.norm(p_ref, axis=1))), 1e-3)
    return L[problem.free]


NOISE_MOVED = 0.1         # a noise estimate this share off the one a fit ran under: refitted,
NOISE_ROUNDS = 3          # at most this many times, until the estimate stays


def at_its_own_noise(problem: Problem, batch: Batch, fit: LocalFit, ran_under: NoiseModel):
    """``fit`` (whose state is the minimum under ``ran_under``, its noise estimated at the end)
    refitted under its own noise, held, and estimated again until the estimate stays (at most
    ``NOISE_ROUNDS`` times), where it differs from ``ran_under`` by more than ``NOISE_MOVED``
    in some component; else, or where a refit does not converge, ``fit`` as it was. The
    one-sigma is the estimate's, and so must the minimum be: with a robot error ten times the
    sensor's the rotations were 1.2-1.8 times their one-sigma, 0.9 with the same noise given."""
    if not fit.converged or not _moved(fit.noise, ran_under):
        return fit
    state, noise = fit.state, fit.noise
    for _ in range(NOISE_ROUNDS):
        again = local_fit(problem, batch, state, noise, False, max_iter=40, loss0="tukey")
        if not again.converged or len(again.obs.unobservable) > len(fit.obs.unobservable):
            return fit
        moved_to = reestimate(problem, batch, again.linearization(problem, batch), noise)
        if not _moved(moved_to, noise):
            return again            # a fixed point: the minimum under the noise it gives
        state, noise = again.state, moved_to
    # a noise that keeps moving is a model the data do not fit (a stripe 3 % long: chased,
    # the estimate ran away, three directions were lost and the scale no longer named)
    return fit


def _moved(a: NoiseModel, b: NoiseModel) -> bool:
    """Whether a component of ``a`` differs from ``b``'s by more than ``NOISE_MOVED``."""
    return any(abs(x - y) > NOISE_MOVED * max(x, y) for x, y in (
        (a.sensor_m, b.sensor_m), (a.robot_position_m, b.robot_position_m),
        (a.robot_orientation_rad, b.robot_orientation_rad)))
