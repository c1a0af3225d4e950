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
from cellcal.dataset import Dataset, Sample
from cellcal.errors import SolveError
from cellcal.linearization import linearize
from cellcal.model import (Batch, Problem, State, local_coordinates,
                           points_in_reference_frame, residuals, retract)
from cellcal.noise import NoiseModel
from cellcal.references import Sphere
from cellcal.observability import STD_LIMIT_M, Observability, analyse
from cellcal.result import SolveResult
from cellcal.roebrock import solve_roebrock
from cellcal.segment import centre_sensor, segment
from cellcal.stats import median, spread_rows
from cellcal.starts import global_candidates, sphere_centre_starts
from cellcal.candidates import (Candidate, ambiguity, hold_pure_rotations, inlier_rms,
                                 score_all)
from cellcal.diagnostics import finish_diagnostics
from cellcal.empirical import jackknife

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
    lin: object = None          # the linearisation at ``state`` on the batch fitted

    def linearization(self, problem: Problem, batch: Batch):
        """The fit's own linearisation when ``batch`` is the one it ran on, else a new one."""
        if self.lin is not None and self.lin.batch is batch:
            return self.lin
        return linearize(problem, batch, self.state)


MODEL_MARGIN = 0.85      # plain weights are chosen when they predict held-out poses 15 % better
PLAIN_WIDEN = 1.5       # plain weights: robot error shows as per-pose offsets (heavier tails)


def _weights(lin, batch: Batch, noise: NoiseModel, loss: str) -> np.ndarray:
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


def _reestimate(problem, batch, lin, noise: NoiseModel,
                start: NoiseModel | None = None) -> NoiseModel:
    """Noise from the inliers of a fit weighted with ``noise``, judged on a scale no smaller
    than the residuals' own robust spread (a start with too small a noise would otherwise keep
    only the best-fitting poses and shrink the estimate further). ``start``: the noise model
    whose components are estimated, when not ``noise``'s (a plain fit's residuals, the
    per-pose model's components)."""
    var = lin.variance(noise)
    z = gls.standardized(lin.r, var, batch.mask)
    med = float(median(np.abs(z[batch.mask]))) if batch.mask.any() else 0.0
    if med > 0.6745:
        z = z * (0.6745 / med)
    inliers = gls.robust_weights(z, batch.mask, "tukey") > 0
    Z1 = lin.grams(inliers.astype(float))
    return gls.estimate_noise(Z1, inliers.sum(axis=1), lin.P, noise, problem.n_params,
                              start=start)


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
        d = gls.dinv(batch.mask, _weights(lin, batch, noise, loss), noise)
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
                noise = _reestimate(problem, batch, lin, noise)
            continue
        stage = history[stage_start:]           # costs on one scale: since the last switch
        if stall_rel and len(stage) >= 4 and stage[-4] - stage[-1] <= stall_rel * abs(stage[-1]):
            break                      # a search start that crawls: its score is known enough
        stalled = accepted and ne.cost - c_t <= 1e-9 * max(ne.cost, 1e-30)
        if loss == "tukey" and (ratio < step_tol or stalled):
            converged = True
            break
    return state, noise, history, it, converged, lin


def _fit(problem, batch, state, noise, estimate, max_iter=60, loss0="huber",
         search: bool = False, stall: bool | None = None,
         hold: Observability | None = None) -> LocalFit:
    """A local solve from ``state``, then the final noise estimate and covariance.
    ``loss0="tukey"`` skips the Huber stage (a start already at a minimum); ``search``: a
    start being compared with others (looser convergence, and ``stall``: a crawl stops it)."""
    state, noise, history, iterations, conv, lin = _lm(
        problem, batch, state, noise, estimate, max_iter, step_tol=0.5 if search else 0.05,
        loss0=loss0, stall_rel=1e-3 if (search if stall is None else stall) else 0.0, hold=hold)
    if estimate:
        noise = _reestimate(problem, batch, lin, noise)
    w = _weights(lin, batch, noise, "tukey")
    hard = (w > 0).astype(float)                         # inliers count fully for the cov
    ne = gls.normal_equations(lin.grams(gls.dinv(batch.mask, hard, noise)), problem.n_params,
                              noise)
    obs = analyse(ne.H, problem, characteristic_lengths(problem, batch, state), STD_LIMIT_M,
                  guess_std=first_guess_std(problem))
    return LocalFit(state, w, noise, obs, ne.cost, iterations, conv, history, lin)


def _held_at_first_guess(problem: Problem, batch: Batch, fit: LocalFit,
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
    held = _fit(problem, batch, retract(problem, fit.state, dx_all), fit.noise, False,
                max_iter=8, loss0="tukey", hold=fit.obs)
    # held directions are straight lines of a curved model: far along them it may fit no
    # longer (it may fit a little worse: a weak direction had fitted noise)
    (rms_h, n_h), (rms_f, n_f) = inlier_rms(held, batch), inlier_rms(fit, batch)
    return fit if n_h < HOLD_INLIERS * n_f or rms_h > HOLD_RMS * rms_f else held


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
    cached = getattr(batch, "_length_sample", None)       # (a few poses' points, sensor part)
    if cached is None:
        rows = spread_rows(len(batch.A_R), 200)
        few = batch.subset(rows, 50)
        cached = few, max(float(median(np.linalg.norm(few.p_s[few.mask], axis=1))), 1e-3)
        batch._length_sample = cached
    batch, L[3:6] = cached
    if problem.reference_kind == "plane":
        p_ref = points_in_reference_frame(batch, state.X)[batch.mask]
        L[6:8] = max(float(median(np.linalg.norm(p_ref, axis=1))), 1e-3)
    return L[problem.free]


def plausible(fit: LocalFit, batch: Batch, expected: NoiseModel,
              shape_sigma_m: float = 0.0) -> bool:
    """A local fit that explains the data about as well as the expected noise allows
    (``shape_sigma_m``: the per-pose shapes' own spread, a floor for real sensors)."""
    inl = fit.weights > 0.5
    frac = inl.sum() / max(batch.n_points, 1)
    r = residuals(batch, fit.state)
    rms = float(np.sqrt(np.mean(r[inl] ** 2))) if inl.any() else np.inf
    scale = max(np.hypot(expected.sensor_m, expected.robot_position_m), shape_sigma_m)
    return frac >= 0.8 and rms <= PLAUSIBLE_RMS * scale + 2e-4


PLAUSIBLE_RMS = 10.0      # a local fit whose inliers' rms is within this many expected noises
CLUTTER_LIMITS = {        # more than this share of all points rejected: exit 5, mostly clutter
    "stripe": 0.85,
    "point": 0.3,         # a point sensor's readings have no shape search before the fit
    "cloud": 0.95,        # a camera's view holds a small sphere among much else
}
RADIUS_SIGMAS = 5.0       # a stated radius is named wrong when the fitted one is this many
RADIUS_RMS = 0.8          # one-sigma away and fits with at most this share of the rms
SUBSET_TRIM = 0.3         # a point sensor's implausible fit: fits without up to this share of
SUBSET_TRIES = 20         # the poses, and on this many random halves
HOLD_INLIERS = 0.9        # a fit moved back along its held directions keeps this share of its
HOLD_RMS = 1.5            # inliers, and their rms grows at most this much
GUESS_M = 0.010           # a first guess's one-sigma along what the data leave to it ...
GUESS_RAD = np.radians(5.0)   # ... (the paper's method converges from 10 mm / 5 degrees)
START_POINTS = 150        # points per pose used while comparing starts ...
START_TOTAL = 30000       # ... and choosing the weights, at most this many in all (>= 20 a pose)
SEARCH_POINTS = 50        # points per pose while several starts are compared


class ClutterError(SolveError):
    """The data are mostly clutter: the expected shape is found in too few points or poses."""

    exit_code = 5


def _segmented(dataset: Dataset, problem: Problem, noise_floor_m: float | None):
    """(samples with only each pose's shape inliers, the per-pose shapes)."""
    header = dataset.header
    shapes = segment(dataset.samples, problem.sensor_kind, header.reference, noise_floor_m)
    kept = []
    for s, sh in zip(dataset.samples, shapes):
        pts = np.asarray(s.points, dtype=float).reshape(-1, 3)
        inl = sh.inliers
        kept.append(Sample(s.flange, (pts if inl.all() else pts[inl]) if sh.found else pts[:0],
                           id=s.id))
    return kept, shapes


def _starts(problem: Problem, batch: Batch, state0: State, shapes, header) -> list:
    """The starts that cover the known ambiguities, besides the first guess: for a stripe on a
    sphere the centre on either side of the laser plane (closed form from each pose's circle),
    for a cloud on a sphere each pose's sphere centre."""
    out = [("first guess", state0)]
    ref = header.reference
    if problem.reference_kind != "sphere" or shapes is None or problem.radius_free \
            or ref.radius <= 0:
        return out
    rows = batch.pose_index
    if problem.sensor_kind == "stripe":
        for side, name in ((1.0, "+y"), (-1.0, "-y")):
            c = np.full((len(rows), 3), np.nan)
            for k, i in enumerate(rows):
                v = centre_sensor(shapes[i], ref.radius, side)
                if v is not None:
                    c[k] = v
            st = sphere_centre_starts(problem, batch, state0, c)
            if st is not None:
                out.append((f"sphere centre on the sensor's {name} side of the laser plane", st))
    elif problem.sensor_kind == "cloud":
        c = np.full((len(rows), 3), np.nan)
        for k, i in enumerate(rows):
            if shapes[i].found and "c" in shapes[i].params:
                c[k] = shapes[i].params["c"]
        st = sphere_centre_starts(problem, batch, state0, c)
        if st is not None:
            out.append(("sphere centres per pose", st))
    return out


def _pose_subset_candidates(problem: Problem, batch: Batch, state0: State,
                            noise: NoiseModel) -> list[Candidate]:
    """Fits from the first guess on subsets of the poses, each carried to all poses under the
    subset's noise: the poses less the 1, 2, ... (up to ``SUBSET_TRIM``) that the first guess
    explains worst, and ``SUBSET_TRIES`` random halves. With one point a pose a few wild
    readings pull a robust fit of all poses away (there is no pose shape to reject them by); a
    subset without them does not."""
    rows = len(batch.A_R)
    if rows < 8:
        return []
    r0 = np.where(batch.mask, np.abs(residuals(batch, state0)), 0.0).max(axis=1)
    order = np.argsort(r0)
    subsets = [np.sort(order[:rows - k]) for k in range(1, int(SUBSET_TRIM * rows) + 1)]
    rng = np.random.default_rng(0)
    half = max((rows + 1) // 2, problem.n_params + 2)
    subsets += [np.sort(rng.choice(rows, size=half, replace=False))
                for _ in range(SUBSET_TRIES) if half < rows]
    out = []
    for idx in subsets:
        part = _fit(problem, batch.subset(idx), state0, noise, True, 30, search=True)
        whole = _fit(problem, batch, part.state, part.noise, False, 15, loss0="tukey")
        # a few wild readings, not a fit to a part of the data (random readings fit a half)
        if inlier_rms(whole, batch)[1] >= (1.0 - SUBSET_TRIM) * batch.n_points - 1e-9:
            out.append(Candidate("pose subset", whole))
    return out


def solve(dataset: Dataset, method: str = "gls", noise: NoiseModel | None = None,
          global_start: bool | None = None, *, segment_poses: bool = True,
          weights: str = "auto", empirical: bool = True) -> SolveResult:
    """Solve a dataset. ``noise`` overrides the header's and is then trusted as given;
    ``global_start`` None: when needed. ``segment_poses``: find each pose's shape first
    (``cellcal.segment``). ``weights``: ``auto`` (the per-pose noise model or plain per-point
    weights, whichever predicts held-out poses better), ``model`` or ``plain``. ``empirical``:
    compute the leave-one-pose-out jackknife."""
    if method not in METHODS:
        raise SolveError(f"unknown method '{method}' (one of {', '.join(METHODS)})")
    if weights not in ("auto", "model", "plain"):
        raise SolveError(f"unknown weights '{weights}' (auto, model or plain)")
    header = dataset.header
    problem = Problem.from_header(header)
    n_measured = sum(len(s.points) for s in dataset.samples)
    if n_measured == 0:
        raise SolveError(f"{dataset.path}: no sample has any point: nothing to solve")
    if method == "roebrock2006":
        return solve_roebrock(dataset, problem, Batch.from_samples(header.mount,
                                                                   dataset.samples))
    stated = NoiseModel.from_header(header.noise)
    fixed = noise is not None
    prior = noise or stated or NoiseModel()
    estimate = not fixed
    shapes = None
    samples = dataset.samples
    if segment_poses and problem.sensor_kind != "point":
        samples, shapes = _segmented(dataset, problem, prior.sensor_m if (stated or fixed)
                                     else None)
    batch = Batch.from_samples(header.mount, samples).for_reference(header.reference)
    n_total = n_measured * batch.per_point           # residuals of every measured point
    skipped = [s for s in (shapes or []) if not s.found]
    if batch.n_points == 0 or len(batch.A_R) == 0:
        raise ClutterError(f"{dataset.path}: mostly clutter: no pose shows the expected "
                           f"{shapes[0].shape if shapes else 'surface'} (all {len(skipped)} "
                           "poses left out)")
    state0 = State(header.initial, header.reference)
    per_pose = int(np.clip(START_TOTAL // max(len(batch.A_R), 1), 20, START_POINTS))
    sub = batch if batch.mask.shape[1] <= per_pose else \
        batch.subset(np.arange(len(batch.A_R)), per_pose)
    # the search uses plain per-point weights (one objective for every start, scored alike)
    search = prior if fixed else NoiseModel(float(np.hypot(prior.sensor_m,
                                                           prior.robot_position_m)), 0.0, 0.0)
    starts = _starts(problem, batch, state0, shapes, header)
    # one start: its fit, when it converges, is the plain (or given-noise) fit itself
    one = len(starts) == 1 and not global_start
    # several starts are compared on fewer points a pose; the best is refitted on ``sub``
    look = sub if one else sub.thin(SEARCH_POINTS)[0]
    cands = [Candidate(lbl, _fit(problem, look, st, search, estimate, max_iter=30,
                                 search=not one, stall=True)) for lbl, st in starts]
    score_all(cands, look)
    best = min(cands, key=lambda c: c.score)
    used_global = False
    sigmas = [sh.sigma_m for sh in shapes or [] if sh.found and np.isfinite(sh.sigma_m)]
    shape_sigma = float(median(sigmas)) if sigmas else 0.0
    single = one and best.fit.converged
    # a lone start's full fit that has not converged in its iterations is no answer either
    if global_start or (global_start is None and (
            not plausible(best.fit, look, prior, shape_sigma) or (one and not single))):
        single = False
        for st in global_candidates(problem, look, state0):
            cands.append(Candidate("orientation search", _fit(problem, look, st, search,
                                                              estimate, 30, search=True)))
        if problem.sensor_kind == "point":
            cands += _pose_subset_candidates(problem, look, state0, search)
        score_all(cands, look)
        best = min(cands, key=lambda c: c.score)
        used_global = best.label in ("orientation search", "pose subset") or bool(global_start)
    # the weights are chosen on the subsample, then the chosen fit is polished on all points
    fits = {}
    if fixed:
        fits["given"] = best.fit if single else \
            _fit(problem, sub, best.fit.state, prior, False, loss0="tukey")
    else:
        fits["plain"] = best.fit if single else \
            _fit(problem, sub, best.fit.state, best.fit.noise, True, loss0="tukey")
        if weights != "plain":
            model_prior = stated or NoiseModel()
            model_prior = NoiseModel(max(model_prior.sensor_m, 1e-9),
                                     model_prior.robot_position_m or 3e-5,
                                     model_prior.robot_orientation_rad or 2e-5)
            # from the plain fit's minimum the Huber stage has nothing left to do: the noise
            # is estimated there at once and the fit goes on with Tukey's weights
            plain = fits["plain"]
            start_noise = _reestimate(problem, sub, plain.linearization(problem, sub),
                                      plain.noise, start=model_prior)
            fits["model"] = _fit(problem, sub, plain.state, start_noise, True, max_iter=40,
                                 loss0="tukey")
    res = refine_and_judge(problem, batch, sub, dataset, fits, weights, empirical, stated,
                           used_global, state0)
    hold_pure_rotations(res, state0)
    res.starts = [{"start": c.label, "score": c.score, "converged": bool(c.fit.converged)}
                  for c in cands]
    anchor = fits.get("given") or fits["plain"]
    ambiguity(res, best, cands, problem, anchor=anchor.state,
               refine=lambda st: _fit(problem, sub, st, anchor.noise, False,
                                      loss0="tukey").state, batch=sub)
    if not res.determines_nothing:
        _check_radius(res, problem, sub, anchor.noise)
    finish_diagnostics(res, problem, batch, n_total, shapes, dataset,
                       CLUTTER_LIMITS[problem.sensor_kind])
    if res.determines_nothing:          # (mostly clutter leaves no one-sigma either)
        res.sensor_pose, res.reference = state0.X, state0.reference
    if res.clutter:                     # a fit to clutter has no rival worth naming
        res.ambiguous, res.alternatives = "", []
    return res


def _check_radius(res: SolveResult, problem: Problem, batch: Batch, noise: NoiseModel) -> None:
    """A sphere of stated radius refitted with its radius free (from the result, on ``batch``):
    a radius that differs by more than ``RADIUS_SIGMAS`` of its one-sigma and 0.2 %, and fits
    the points markedly better, is named (a wrong radius biases the sensor pose, and the
    residuals would otherwise be blamed on the sensor)."""
    ref = res.reference
    if not isinstance(ref, Sphere) or problem.radius_free or ref.radius <= 0:
        return
    free = Problem(problem.mount, problem.sensor_kind, "sphere", True, problem.hold)
    start = State(res.sensor_pose, Sphere(ref.center, ref.radius, False))
    # both fitted on ``batch`` under the same plain noise: the stated radius one step from the
    # result (polished under other weights, on all points), the free one to convergence
    stated = _fit(problem, batch, State(res.sensor_pose, ref), noise, False, max_iter=1,
                  loss0="tukey")
    fit = _fit(free, batch, start, noise, False, max_iter=15, loss0="tukey")
    sd = fit.obs.std[list(free.free).index(len(free.all_names) - 1)]
    rms_s, rms_f = inlier_rms(stated, batch)[0], inlier_rms(fit, batch)[0]
    fitted = fit.state.reference.radius
    wrong = sd is not None and fit.converged and abs(fitted - ref.radius) > max(
        RADIUS_SIGMAS * sd, 0.002 * ref.radius) and rms_f <= RADIUS_RMS * rms_s
    res.radius_check = {"stated_m": ref.radius, "fitted_m": fitted, "std_m": sd,
                        "rms_stated_m": rms_s, "rms_fitted_m": rms_f, "wrong": bool(wrong)}
    if not wrong:
        return
    res.warnings.append(
        f"the sphere's radius looks wrong: the points fit a radius of {fitted * 1e3:.3f} mm "
        f"(one-sigma {sd * 1e3:.3f} mm), not the stated {ref.radius * 1e3:.3f} mm, with an rms "
        f"of {rms_f * 1e3:.4f} mm against {rms_s * 1e3:.4f} mm; a wrong radius moves the "
        "sensor pose: check the reference's radius (or set radius_known: false)")


def _per_component(problem: Problem, values, like: list) -> tuple[list, list]:
    """Values over the freed parameters -> (position 3, orientation 3), None where ``like``
    (the model std over position + orientation) is None."""
    full: list = [None] * len(problem.all_names)
    for k, i in enumerate(problem.free):
        full[i] = float(values[k])
    out = [None if like[j] is None else full[j] for j in range(6)]
    return out[:3], out[3:]


def _sandwich(problem, batch, fit: LocalFit, model: NoiseModel) -> Observability:
    """The plain-weights estimate's covariance under the per-pose noise model:
    ``H^-1 M H^-1`` with ``H = sum J^T W J`` and ``M = sum J^T W Sigma_i W J``
    (``Sigma_i`` the model's covariance of pose i, ``W`` the plain weights), on the observable
    subspace; the held and unobservable components keep a None std."""
    P = problem.n_params
    lin = fit.linearization(problem, batch)
    hard = np.where(batch.mask, fit.weights > 0, False).astype(float)
    Z = lin.grams(hard)
    s2 = max(fit.noise.sensor_m, 1e-12) ** 2
    JJ = Z[:, 1:1 + P, 1:1 + P].sum(axis=0)
    JG = Z[:, 1:1 + P, 1 + P:7 + P] * model.robot_sqrt_cov          # (n, P, 6)
    M = (model.sensor_m ** 2 * JJ + np.einsum("npk,nqk->pq", JG, JG)) / s2 ** 2
    cov_h = fit.obs.covariance                                      # H^-1 on the observable part
    cov = cov_h @ M @ cov_h
    obs = fit.obs
    std = [None if v is None else float(np.sqrt(max(cov[k, k], 0.0)))
           for k, v in enumerate(obs.std)]
    full: list = [None] * len(problem.all_names)
    for k, i in enumerate(problem.free):
        full[i] = std[k]
    return Observability(cov, std, obs.null_space, obs.unobservable, full[:3], full[3:6])


def _jackknife_of(problem, batch, f: LocalFit, inliers: np.ndarray | None = None):
    """``inliers``: the points judged (default: the fit's own); a comparison of weightings
    judges both on the same points."""
    P = problem.n_params
    hard = (f.weights > 0) if inliers is None else inliers
    return jackknife(f.linearization(problem, batch), hard.astype(float),
                     batch.mask, f.noise, P, f.obs.observable_basis)


def refine_and_judge(problem, batch, sub, dataset, fits: dict, weights: str, empirical: bool,
                     stated: NoiseModel | None, used_global: bool,
                     state0: State | None = None) -> SolveResult:
    """Choose the weights by leave-one-pose-out prediction (``fits``: ``plain`` and ``model``
    local fits on the subsample ``sub``, or one ``given``), polish the chosen one on all points
    of ``batch``, add the jackknife one-sigma and the check of the header's noise against the
    residuals."""
    common = np.logical_and.reduce([f.weights > 0 for f in fits.values()])
    jks = {name: _jackknife_of(problem, sub, f, common) for name, f in fits.items()} \
        if empirical else {}
    if "given" in fits:
        chosen = "given"
    elif "model" not in fits:
        chosen = "plain"
    elif weights == "model" or not empirical or jks.get("plain") is None \
            or jks.get("model") is None:
        chosen = "model"
    else:
        # plain weights are chosen when they predict held-out poses better by more than 15 %
        # (the figure is noisy: on simulated data, where the model is right, plain weights
        # predict up to 10 % better with 10-20 poses, and chosen there they cost 1.5-3x in
        # rotation on designed plans); otherwise the per-pose model
        better = jks["plain"].prediction_error_m < MODEL_MARGIN * jks["model"].prediction_error_m
        chosen = "plain" if better else "model"
    paired = _paired_difference(jks.get("model"), jks.get("plain"))
    judged = dict(jks)                  # the figures the choice was made on (the subsample)
    fit = fits[chosen]
    polished = fit
    if sub is not batch:
        # the noise judged on the subsample is kept: what was chosen is what is polished
        polished = _fit(problem, batch, fit.state, fit.noise, False, max_iter=8, loss0="tukey")
    if state0 is not None:
        polished = _held_at_first_guess(problem, batch, polished, state0)
    if polished is not fit:
        fit = polished
        if empirical:
            jks[chosen] = _jackknife_of(problem, batch, fit)
    model_noise = fits["model"].noise if "model" in fits else fit.noise
    if chosen == "plain" and "model" in fits:
        fit.obs = _sandwich(problem, batch, fit, model_noise)
    res = _result(problem, batch, dataset, fit, used_global)
    res.weights = "plain" if chosen == "plain" else "model"
    res.model_noise = model_noise
    if judged.get("plain") is not None or judged.get("model") is not None:
        res.prediction_error = {
            "model_m": judged["model"].prediction_error_m if judged.get("model") else None,
            "plain_m": judged["plain"].prediction_error_m if judged.get("plain") else None,
            "given_m": judged["given"].prediction_error_m if judged.get("given") else None,
            "chosen": res.weights, "groups": next(j.groups for j in judged.values() if j),
            "model_minus_plain_m": paired[0], "model_minus_plain_se_m": paired[1]}
    jk = jks.get(chosen)
    like = res.std_position + res.std_orientation
    if jk is not None:
        res.std_position_empirical, res.std_orientation_empirical = \
            _per_component(problem, jk.std_free, like)
    if stated is not None and "model" in fits:
        est = model_noise
        ratio_s = est.sensor_m / max(stated.sensor_m, 1e-12)
        rp = est.robot_position_m / max(stated.robot_position_m, 1e-12) \
            if stated.robot_position_m > 0 else float("nan")
        ro = est.robot_orientation_rad / max(stated.robot_orientation_rad, 1e-12) \
            if stated.robot_orientation_rad > 0 else float("nan")
        total_est = np.hypot(est.sensor_m, est.robot_position_m)
        total_stated = np.hypot(stated.sensor_m, stated.robot_position_m)
        ratio = total_est / max(total_stated, 1e-12)
        agrees = 0.5 <= ratio_s <= 2.0 and 0.5 <= ratio <= 2.0
        res.noise_check = {"stated": stated.to_dict(), "estimated": est.to_dict(),
                           "ratio_sensor": ratio_s, "ratio_robot_position": rp,
                           "ratio_robot_orientation": ro, "agrees": bool(agrees)}
        if not agrees:
            word = "optimistic" if ratio_s > 1 or ratio > 1 else "pessimistic"
            res.warnings.append(
                f"the header's noise (sensor {stated.sensor_m * 1e3:.4f} mm, robot "
                f"{stated.robot_position_m * 1e3:.4f} mm) is {word}: the residuals say sensor "
                f"{est.sensor_m * 1e3:.4f} mm, robot {est.robot_position_m * 1e3:.4f} mm / "
                f"{np.degrees(est.robot_orientation_rad):.5f} deg; the estimate is used")
    return res


def _paired_difference(model, plain) -> tuple:
    """(model minus plain held-out rms, its standard error), m, from the two jackknives' per
    group squared sums on the same points (a paired comparison over pose groups); Nones when
    either is missing."""
    if model is None or plain is None or model.group_ss is None or plain.group_ss is None \
            or len(model.group_ss) != len(plain.group_ss) or len(model.group_ss) < 3:
        return None, None
    n = max(float(model.group_counts.sum()), 1.0)
    e = np.asarray(model.group_ss) - np.asarray(plain.group_ss)       # per group, m^2
    K = len(e)
    se_ms = float(np.sqrt(K * np.var(e, ddof=1))) / n                 # of the mean-square gap
    scale = model.prediction_error_m + plain.prediction_error_m
    return (model.prediction_error_m - plain.prediction_error_m,
            se_ms / scale if scale > 0 else None)


def _result(problem, batch, dataset, fit: LocalFit, used_global: bool) -> SolveResult:
    """Residuals, rms and outliers per measured point (a fixed point's: the distance from it;
    an outlier when a component is rejected)."""
    inl_all = (fit.weights > 0) & batch.mask
    r = residuals(batch, fit.state)
    if batch.axes is not None:
        r = np.sqrt(batch.per_point_view(r * r, np.sum))
    mask, inl = batch.per_point_view(batch.mask), batch.per_point_view(inl_all)
    vals = r[inl]
    per_pose = [np.array([]) for _ in dataset.samples]
    for k, i in enumerate(batch.pose_index):
        per_pose[i] = r[k, mask[k]]
    obs = fit.obs
    converged = fit.converged and bool(np.isfinite(vals).all())
    msg = "converged" if converged else "did not converge within the iteration limit"
    return SolveResult(
        sensor_pose=fit.state.X, reference=fit.state.reference, converged=converged,
        iterations=fit.iterations,
        rms=float(np.sqrt(np.mean(vals ** 2))) if vals.size else float("nan"),
        max_abs=float(np.abs(vals).max()) if vals.size else float("nan"),
        std_position=obs.std_position, std_orientation=obs.std_orientation,
        unobservable=obs.unobservable, outliers=int((mask & ~inl).sum()),
        method="gls", noise=fit.noise, history=fit.history, residuals_per_pose=per_pose,
        message=msg, covariance=obs.covariance, global_start=used_global, inliers=inl_all)
