"""``solve(dataset)``: the sensor pose and the reference object, estimated together.

Default method ``gls``: per-point point-to-surface residuals, analytic Jacobians, generalised
least squares with the per-pose noise model (``cellcal.gls``), Levenberg-Marquardt steps on the
manifold (``cellcal.model.retract``), Huber then Tukey IRLS weights against outliers, noise
estimated from the data when the header gives none, unobservable directions held and named
(``cellcal.observability``), and a global start when the first guess is far off
(``cellcal.starts``). Method ``roebrock2006``: the seed paper's method (``cellcal.roebrock``).

Here: the starts, compared and the best kept (``cellcal.candidates``), the two weightings fitted,
the radius check and the run's order; one local fit is ``cellcal.local_fit``, the choice between
the weightings and what is judged beside it ``cellcal.refine``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cellcal.candidates import (Candidate, ambiguity, hold_pure_rotations, inlier_rms,
                                 score_all)
from cellcal.dataset import Dataset, Sample
from cellcal.diagnostics import finish_diagnostics, implausible_noise
from cellcal.errors import SolveError
from cellcal.local_fit import (LocalFit, at_its_own_noise, converged_or_start, local_fit,
                               reestimate)
from cellcal.model import Batch, Problem, State, residuals
from cellcal.noise import NoiseModel
from cellcal.noise_check import (check_stated, estimate_degrees_of_freedom,
                                  few_degrees_warning, typical_arm_floor)
from cellcal.pose_screen import far_poses, repeated_poses, report_screened, unit_slip
from cellcal.refine import refine_and_judge
from cellcal.references import Sphere
from cellcal.result import SolveResult
from cellcal.roebrock import solve_roebrock
from cellcal.segment import centre_sensor, needed_text, segment
from cellcal.stats import median
from cellcal.starts import global_candidates, sphere_centre_starts

METHODS = ("gls", "roebrock2006")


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
SMALL_TRIES = 40          # then this many random subsets of the parameters' number and
SMALL_EXTRA = 4           # this many more poses, from the best fit so far
START_POINTS = 150        # points per pose used while comparing starts ...
START_TOTAL = 30000       # ... and choosing the weights, at most this many in all (>= 20 a pose)
START_FACTOR = 3.0        # a statement this far from the plain fit's noise is rescaled first
SEARCH_POINTS = 50        # points per pose while several starts are compared


class ClutterError(SolveError):
    """The data are mostly clutter: the expected shape is found in too few points or poses."""

    exit_code = 5


def _in_a_fixed_order(samples: list[Sample]) -> list[Sample]:
    """Each pose's points ordered along the sensor's x (then y, z where x ties): the shape
    search and the subsample pick points by their place in the list, and with a file's points
    shuffled the real 40 mm sphere's result moved by up to 0.17 of its one-sigma."""
    out = []
    for s in samples:
        p = np.asarray(s.points, dtype=float).reshape(-1, 3)
        if len(p) > 1:
            order = np.argsort(p[:, 0], kind="stable")
            x = p[order, 0]
            if (x[1:] == x[:-1]).any():
                order = np.lexsort((p[:, 2], p[:, 1], p[:, 0]))
            if (order[1:] < order[:-1]).any():
                s = replace(s, points=p[order])
        out.append(s)
    return out


def _nothing_found(dataset: Dataset, shapes, skipped) -> ClutterError:
    """The error for a dataset none of whose poses keeps a point: where a best shape was found
    on too small a share of a pose's points, that share and what to do."""
    shape = shapes[0].shape if shapes else "surface"
    small = [s for s in skipped if s.params]     # a best shape, on too few of the points
    if not small:
        return ClutterError(f"{dataset.path}: mostly clutter: no pose shows the expected "
                            f"{shape} (all {len(skipped)} poses left out)")
    return ClutterError(
        f"{dataset.path}: mostly clutter: in no pose does the expected {shape} hold enough of "
        f"the points (all {len(skipped)} poses left out; pose {small[0].id}: {small[0].reason}, "
        f"and a pose's {shape} must hold at least {needed_text(shape)}): let the reference "
        "fill more of the view (closer, or the view cropped to it)")


def _screened_batch(samples: list[Sample], repeats: dict, header) -> tuple[Batch, dict]:
    """(the batch of ``samples`` without the repeated poses (``repeats``) and the far ones,
    {sample index: distance (m)} of the far ones). Far is judged on the shapes' points:
    clutter does not make a pose far, nor hide one."""
    samples = [replace(s, points=np.zeros((0, 3))) if i in repeats else s
               for i, s in enumerate(samples)]
    batch = Batch.from_samples(header.mount, samples).for_reference(header.reference)
    far_rows = far_poses(batch, header.initial)
    far = {int(batch.pose_index[r]): d for r, d in far_rows.items()}
    if far_rows:
        batch = batch.subset(np.array([r for r in range(len(batch.A_R)) if r not in far_rows]))
    return batch, far


def _segmented(samples: list[Sample], problem: Problem, reference, noise_floor_m: float | None):
    """(samples with only each pose's shape inliers, the per-pose shapes)."""
    shapes = segment(samples, problem.sensor_kind, reference, noise_floor_m)
    kept = []
    for s, sh in zip(samples, shapes):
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
                            noise: NoiseModel, small: bool = False) -> list[Candidate]:
    """Fits from ``state0`` on subsets of the poses, each carried to all poses under the
    subset's noise: the poses less the 1, 2, ... (up to ``SUBSET_TRIM``) that ``state0``
    explains worst, and ``SUBSET_TRIES`` random halves; ``small``: ``SMALL_TRIES`` random
    subsets of ``n_params + SMALL_EXTRA`` poses instead (from the best fit so far: a subset
    that small is often free of every wild reading, a half hardly ever is). With one point a
    pose a few wild readings pull a robust fit of all poses away (there is no pose shape to
    reject them by); a subset without them does not."""
    rows = len(batch.A_R)
    if rows < 8:
        return []
    subsets = []
    if small:
        size, tries = problem.n_params + SMALL_EXTRA, SMALL_TRIES
    else:
        r0 = np.where(batch.mask, np.abs(residuals(batch, state0)), 0.0).max(axis=1)
        order = np.argsort(r0)
        subsets = [np.sort(order[:rows - k]) for k in range(1, int(SUBSET_TRIM * rows) + 1)]
        size, tries = max((rows + 1) // 2, problem.n_params + 2), SUBSET_TRIES
    rng = np.random.default_rng(0)
    # drawn over the poses in the order of their flange positions, not the file's: with the
    # lines shuffled the result moved by up to 0.02 of its one-sigma
    canon = np.lexsort(batch.A_t.T[::-1])
    subsets += [np.sort(canon[rng.choice(rows, size=size, replace=False)])
                for _ in range(tries) if size < rows]
    out = []
    for idx in subsets:
        part = local_fit(problem, batch.subset(idx), state0, noise, True, 30, search=True)
        whole = local_fit(problem, batch, part.state, part.noise, False, 15, loss0="tukey")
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
    compute the leave-one-pose-out jackknife. A fit that breaks down numerically (data no
    calibration can fit: rotations in degrees) is a ``SolveError`` saying so."""
    try:
        return _solve(dataset, method, noise, global_start, segment_poses, weights, empirical)
    except np.linalg.LinAlgError as e:
        raise SolveError(f"{dataset.path}: the fit broke down numerically ({e}): the flange "
                         "poses and the points are far from anything a calibration fits; check "
                         "the flange poses (metres, a rotation vector in radians) and the "
                         "points' units (metres)") from None


def _solve(dataset: Dataset, method: str, noise: NoiseModel | None, global_start: bool | None,
           segment_poses: bool, weights: str, empirical: bool) -> SolveResult:
    """``solve``'s work (its arguments)."""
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
    exact = bool(header.noise) and stated is None   # "sensor": 0 (see NoiseModel.from_header)
    fixed = noise is not None
    prior = noise or stated or NoiseModel()
    estimate = not fixed
    shapes = None
    slip = unit_slip(dataset)
    if slip:
        raise SolveError(f"{dataset.path}: {slip}")
    repeats = repeated_poses(dataset.samples)    # a pose recorded twice counts once
    samples = _in_a_fixed_order(dataset.samples)
    if segment_poses and problem.sensor_kind != "point":
        samples, shapes = _segmented(samples, problem, header.reference,
                                     prior.sensor_m if (stated or fixed) else None)
    batch, far = _screened_batch(samples, repeats, header)
    n_repeated = sum(len(dataset.samples[i].points) for i in repeats)
    n_total = (n_measured - n_repeated) * batch.per_point   # every measured point's residuals
    skipped = [s for s in (shapes or []) if not s.found]
    if batch.n_points == 0 or len(batch.A_R) == 0:
        raise _nothing_found(dataset, shapes, skipped)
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
    cands = [Candidate(lbl, local_fit(problem, look, st, search, estimate, max_iter=30,
                                      search=not one, stall=True)) for lbl, st in starts]
    score_all(cands, look)
    best = min(cands, key=lambda c: c.score)
    used_global = False
    sigmas = [sh.sigma_m for sh in shapes or [] if sh.found and np.isfinite(sh.sigma_m)]
    shape_sigma = float(median(sigmas)) if sigmas else 0.0
    plausible_best = plausible(best.fit, look, prior, shape_sigma) \
        if global_start is None or (one and not best.fit.converged) else True
    if one and not best.fit.converged and plausible_best:
        # a lone start that crawled (a pose set that barely sees some direction) is carried
        # on before anything else is tried: other starts would land elsewhere along what the
        # data barely see, and be scored on it
        more = local_fit(problem, look, best.fit.state, best.fit.noise, estimate, max_iter=60,
                         loss0="tukey")
        if more.converged:
            best = cands[0] = Candidate(best.label, more)
            score_all(cands, look)
    single = one and best.fit.converged
    # a lone start's full fit that has not converged in its iterations is no answer either
    if global_start or (global_start is None and (
            not plausible_best or (one and not single))):
        single = False
        for st in global_candidates(problem, look, state0):
            cands.append(Candidate("orientation search",
                                   local_fit(problem, look, st, search, estimate, 30,
                                             search=True)))
        if problem.sensor_kind == "point":
            cands += _pose_subset_candidates(problem, look, state0, search)
            score_all(cands, look)
            # small subsets from the best fit so far: with 8 of 40 readings wild no half left
            # them all out, and the result was 4-5 one-sigma off
            start = min(cands, key=lambda c: c.score).fit.state
            cands += _pose_subset_candidates(problem, look, start, search, small=True)
        score_all(cands, look)
        best = min(cands, key=lambda c: c.score)
        used_global = best.label in ("orientation search", "pose subset") or bool(global_start)
    # the weights are chosen on the subsample, then the chosen fit is polished on all points
    fits = {}
    check = dof = None
    floored = False
    if fixed:
        fits["given"] = best.fit if single else \
            local_fit(problem, sub, best.fit.state, prior, False, loss0="tukey")
    else:
        fits["plain"] = best.fit if single else \
            local_fit(problem, sub, best.fit.state, best.fit.noise, True, loss0="tukey")
        if weights != "plain":
            model_prior = stated or NoiseModel()
            model_prior = NoiseModel(max(model_prior.sensor_m, 1e-9),
                                     model_prior.robot_position_m or 3e-5,
                                     model_prior.robot_orientation_rad or 2e-5)
            # from the plain fit's minimum the Huber stage has nothing left to do: the noise
            # is estimated there at once and the fit goes on with Tukey's weights
            plain = fits["plain"]
            # a statement far from the residuals' own size is no start for the estimate:
            # from ten times too much noise or more the robot's part was lost (estimated 0,
            # the one-sigma 2-3 times too small; an outside audit); scaled to that size, its
            # proportions are kept
            f = plain.noise.sensor_m / model_prior.sensor_m
            if not 1.0 / START_FACTOR <= f <= START_FACTOR:
                model_prior = model_prior.scaled(f, f)
            start_noise = reestimate(problem, sub, plain.linearization(problem, sub),
                                     plain.noise, start=model_prior)
            fits["model"] = converged_or_start(problem, sub, local_fit(
                problem, sub, plain.state, start_noise, True, max_iter=40, loss0="tukey"),
                plain, start_noise, True)
            fits["model"] = at_its_own_noise(problem, sub, fits["model"], start_noise)
            if stated is not None:
                # the statement tested on the fit it weights (what its test assumes); it stands
                # when the residuals do not reject it (its one-sigma: ``NoiseCheck.raised``)
                as_stated = converged_or_start(problem, sub, local_fit(
                    problem, sub, fits["model"].state, stated, False, max_iter=40,
                    loss0="tukey"), fits["model"], stated, False)
                check = check_stated(problem, sub, as_stated, fits["model"])
                if check.agrees:
                    fits["model"] = as_stated
            if check is None or not check.agrees:
                dof = estimate_degrees_of_freedom(problem, sub, fits["model"])
                floor = typical_arm_floor(problem, sub, fits["model"], dof)
                if floor is not None:
                    # weighted and judged under at least a typical arm's robot noise
                    floored, (typical, dof) = True, floor
                    fits["model"] = converged_or_start(problem, sub, local_fit(
                        problem, sub, fits["model"].state, typical, False, max_iter=40,
                        loss0="tukey"), fits["model"], typical, False)
    res = refine_and_judge(problem, batch, sub, dataset, fits, weights, empirical, check,
                           used_global, state0)
    if not fixed:                       # the noise the fits estimated: the model's, the chosen
        res.failure = next((f for f in (implausible_noise(n, problem.sensor_kind)
                                        for n in (res.model_noise, res.noise)) if f), "")
    res.noise_dof = dof
    if exact:
        res.warnings.append("the header's noise says the sensor is exact (noise.sensor: 0), "
                            "which no sensor is: it is not used, the noise is estimated from "
                            "the residuals")
    few = few_degrees_warning(len(dataset.samples), dof, floored)
    if few:
        res.warnings.append(few)
    hold_pure_rotations(res, state0)
    res.starts = [{"start": c.label, "score": c.score, "converged": bool(c.fit.converged)}
                  for c in cands]
    anchor = fits.get("given") or fits["plain"]
    ambiguity(res, best, cands, problem, anchor=anchor.state,
               refine=lambda st: local_fit(problem, sub, st, anchor.noise, False,
                                           loss0="tukey").state, batch=sub)
    if not res.determines_nothing:
        _check_radius(res, problem, sub, anchor.noise)
    finish_diagnostics(res, problem, batch, n_total, shapes, dataset,
                       CLUTTER_LIMITS[problem.sensor_kind])
    report_screened(res, dataset, repeats, far)
    if res.determines_nothing:          # (mostly clutter and a failure leave no one-sigma)
        res.sensor_pose, res.reference = state0.X, state0.reference
    if res.clutter or res.failure:      # a fit to clutter has no rival worth naming
        res.ambiguous, res.alternatives = "", []
    return res


def _check_radius(res: SolveResult, problem: Problem, batch: Batch, noise: NoiseModel) -> None:
    """A sphere of stated radius refitted with its radius free (from the result, on ``batch``):
    a radius that differs by more than ``RADIUS_SIGMAS`` of its one-sigma and 0.2 %, and fits
    the points markedly better, is named, and for a stripe or a camera the result is a failure
    (a wrong radius biases the sensor pose, and the residuals would otherwise be blamed on the
    sensor)."""
    ref = res.reference
    if not isinstance(ref, Sphere) or problem.radius_free or ref.radius <= 0:
        return
    free = Problem(problem.mount, problem.sensor_kind, "sphere", True, problem.hold)
    start = State(res.sensor_pose, Sphere(ref.center, ref.radius, False))
    # both fitted on ``batch`` under the same plain noise: the stated radius one step from the
    # result (polished under other weights, on all points), the free one to convergence
    stated = local_fit(problem, batch, State(res.sensor_pose, ref), noise, False, max_iter=1,
                       loss0="tukey")
    fit = local_fit(free, batch, start, noise, False, max_iter=15, loss0="tukey")
    sd = fit.obs.std[list(free.free).index(len(free.all_names) - 1)]
    rms_s, rms_f = inlier_rms(stated, batch)[0], inlier_rms(fit, batch)[0]
    fitted = fit.state.reference.radius
    wrong = sd is not None and fit.converged and abs(fitted - ref.radius) > max(
        RADIUS_SIGMAS * sd, 0.002 * ref.radius) and rms_f <= RADIUS_RMS * rms_s
    res.radius_check = {"stated_m": ref.radius, "fitted_m": fitted, "std_m": sd,
                        "rms_stated_m": rms_s, "rms_fitted_m": rms_f, "wrong": bool(wrong)}
    if not wrong:
        return
    text = (f"the sphere's radius looks wrong: the points fit a radius of {fitted * 1e3:.3f} mm "
            f"(one-sigma {sd * 1e3:.3f} mm), not the stated {ref.radius * 1e3:.3f} mm, with an "
            f"rms of {rms_f * 1e3:.4f} mm against {rms_s * 1e3:.4f} mm; a wrong radius moves the "
            "sensor pose: check the reference's radius (or set radius_known: false)")
    if problem.sensor_kind == "point":
        # one reading a pose: a few wild ones a free radius takes up look the same
        res.warnings.append(text)
    else:
        # no result (exit 1): fitted to the stated radius the pose was 4-41 of its one-sigma
        # off with 0.5-2.5 % (an outside audit), and the radius's error is in no one-sigma
        res.failure = text + "; no result is given"

