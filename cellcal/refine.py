"""The weights chosen by held-out prediction, the chosen fit polished on all points, and what is
judged beside it: the jackknife one-sigma, the plain weights' covariance under the per-pose
model, the check of the header's noise, the result per measured point (``SolveResult``).

Units: m and rad; one-sigmas per component (position x, y, z; orientation as a rotation
vector), None where the data determine nothing.
"""

from __future__ import annotations

import numpy as np

from cellcal.candidates import separating_hint
from cellcal.cost_profile import hold_flat_directions
from cellcal.empirical import jackknife
from cellcal.local_fit import (LocalFit, characteristic_lengths, converged_or_start,
                               held_at_first_guess, local_fit, observability_at)
from cellcal.model import Problem, State, residuals
from cellcal.noise import NoiseModel
from cellcal.noise_check import NoiseCheck
from cellcal.observability import STD_LIMIT_M, Observability
from cellcal.result import SolveResult

MODEL_MARGIN = 0.85      # plain weights are chosen when they predict held-out poses 15 % better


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


def _determined_under(problem, batch, fit: LocalFit, model: NoiseModel) -> bool:
    """Whether ``fit``'s covariance under ``model`` (``_sandwich``) stays within
    ``STD_LIMIT_M`` (metre-equivalent) along every direction."""
    cov = _sandwich(problem, batch, fit, model).covariance
    L = characteristic_lengths(problem, batch, fit.state)
    return bool(np.linalg.eigvalsh(cov * np.outer(L, L))[-1] <= STD_LIMIT_M ** 2)


def _jackknife_of(problem, batch, f: LocalFit, inliers: np.ndarray | None = None):
    """``inliers``: the points judged (default: the fit's own); a comparison of weightings
    judges both on the same points."""
    P = problem.n_params
    hard = (f.weights > 0) if inliers is None else inliers
    return jackknife(f.linearization(problem, batch), hard.astype(float),
                     batch.mask, f.noise, P, f.obs.observable_basis)


def refine_and_judge(problem, batch, sub, dataset, fits: dict, weights: str, empirical: bool,
                     check: NoiseCheck | None, used_global: bool,
                     state0: State | None = None) -> SolveResult:
    """Choose the weights by leave-one-pose-out prediction (``fits``: ``plain`` and ``model``
    local fits on the subsample ``sub``, or one ``given``), polish the chosen one on all points
    of ``batch``, add the jackknife one-sigma and the check of the header's noise against the
    residuals (``check``, made on the per-pose model's fit; its estimate is the model's noise
    unless the statement agrees)."""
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
        # ... and when, under the model, they still determine every direction (their one-sigma
        # there is no number the fit's own analysis judged: flange poses that do not fit the
        # points gave 5-185 mm with exit 0)
        chosen = "plain" if better and _determined_under(problem, sub, fits["plain"],
                                                         fits["model"].noise) else "model"
    paired = _paired_difference(jks.get("model"), jks.get("plain"))
    judged = dict(jks)                  # the figures the choice was made on (the subsample)
    fit = fits[chosen]
    polished = fit
    if sub is not batch:
        # the noise judged on the subsample is kept: what was chosen is what is polished (a
        # polish that keeps going where the subsample's fit had stopped keeps that minimum)
        polished = converged_or_start(problem, batch, local_fit(
            problem, batch, fit.state, fit.noise, False, max_iter=8, loss0="tukey"), fit,
            fit.noise, False)
    fitted = polished.state
    if state0 is not None:
        polished = hold_flat_directions(problem, batch, held_at_first_guess(
            problem, batch, polished, state0), state0)
    if polished is not fit:
        fit = polished
        if empirical:
            jks[chosen] = _jackknife_of(problem, batch, fit)
    model_noise = fits["model"].noise if "model" in fits else fit.noise
    # the one-sigma under a statement the residuals agree with: scaled by their overall size
    # where that is larger (the weights stay the statement's)
    spread = check.raised() if check is not None and check.agrees else model_noise
    if chosen == "plain" and "model" in fits:
        fit.obs = _sandwich(problem, batch, fit, spread)
    elif spread != fit.noise:
        fit.obs = observability_at(problem, batch, fit, spread)
    res = _result(problem, batch, dataset, fit, used_global)
    res.fitted_state = fitted if fitted is not fit.state else None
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
    if check is not None:
        res.noise_check = check.to_dict()
        if not check.agrees:
            res.warnings.append(check.warning())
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
    if not converged and obs.unobservable:
        # what keeps a fit going: directions the poses barely see, named
        msg += (f"; the poses barely see the {'; the '.join(d.text for d in obs.unobservable)}"
                f": more poses with different tilts {separating_hint(problem)} would "
                "determine them")
    return SolveResult(
        sensor_pose=fit.state.X, reference=fit.state.reference, converged=converged,
        iterations=fit.iterations,
        rms=float(np.sqrt(np.mean(vals ** 2))) if vals.size else float("nan"),
        max_abs=float(np.abs(vals).max()) if vals.size else float("nan"),
        std_position=obs.std_position, std_orientation=obs.std_orientation,
        unobservable=obs.unobservable, outliers=int((mask & ~inl).sum()),
        method="gls", noise=fit.noise, history=fit.history, residuals_per_pose=per_pose,
        message=msg, covariance=obs.covariance, global_start=used_global, inliers=inl_all)
