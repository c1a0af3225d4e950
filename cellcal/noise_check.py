"""The header's noise checked against the residuals.

Each variance the header states (sensor, robot position, robot orientation) is tested on the
residuals of the fit it weights, over the points the per-pose model's own estimate keeps: one
MINQUE step at the statement (``gls.minque_step``, a score test whose standard errors are the
ones the statement itself implies, so a variance that a few poses happen to underestimate is
not called wrong for it), a ratio above the statement judged on its chi-square tail (with a
few degrees of freedom the ratio is skewed). Data that cannot separate the components
(one point a pose) test one common scale (``gls.stated_scale``). A statement under which
good points would be rejected disagrees too. When nothing disagrees, the statement weights the
per-pose model's fit, and its one-sigma is taken under the statement scaled up by the residuals'
overall size where that is larger (the Birge ratio); otherwise the estimate is used, and a
warning names what disagrees and which way.
Units: m and rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cellcal import gls
from cellcal.formatting import deg, mm
from cellcal.local_fit import LocalFit, inlier_grams
from cellcal.model import Batch, Problem
from cellcal.noise import (DEFAULT_ROBOT_ORIENTATION_RAD, DEFAULT_ROBOT_POSITION_M,
                           NoiseModel)

NOISE_Z = 3.5       # a component this many standard errors ...
NOISE_FACTOR = 1.5  # ... and this factor (one-sigma) from its statement disagrees
LOST_SHARE = 0.01   # a statement under which this share of the estimate's inliers is rejected
MIN_TAIL_DOF = 1.0  # a ratio on fewer degrees of freedom is judged in the plain form
MIN_NOISE_DOF = 5.0  # an estimate on fewer degrees of freedom: its one-sigma is in doubt
TYPICAL_ROBOT = (DEFAULT_ROBOT_POSITION_M, DEFAULT_ROBOT_ORIENTATION_RAD)   # m, rad: a UR's
WARNINGS = ("the header's noise", "the noise is estimated from")   # how the sentences begin
COMPONENTS = ("sensor", "robot_position", "robot_orientation")
_ATTRS = ("sensor_m", "robot_position_m", "robot_orientation_rad")


@dataclass
class NoiseCheck:
    stated: NoiseModel
    estimated: NoiseModel     # the per-pose model's estimate
    z: dict                   # component (or "scale") -> standard errors from the statement;
                              # "rejects": the share of good points it would reject
    variance_ratio: dict      # component -> the estimate over the statement (variances)
    disagree: list            # the components that disagree
    scale_ratio: float = float("nan")   # the inliers' sum of squares over its expectation

    @property
    def agrees(self) -> bool:
        return not self.disagree

    def raised(self) -> NoiseModel:
        """The statement scaled up by the residuals' overall size where that is larger than it
        says (the Birge ratio, ``sqrt(sum r^2 / its expectation)`` when above 1): a statement
        right in spread, blind to a wrong radius or a distorted sensor, would otherwise give a
        one-sigma the residuals themselves contradict. Parts the poses barely see are not
        raised on their own: their estimates scatter tenfold."""
        f = float(np.sqrt(max(self.scale_ratio, 1.0))) if np.isfinite(self.scale_ratio) else 1.0
        return self.stated if f == 1.0 else self.stated.scaled(f, f)

    def to_dict(self) -> dict:
        est, st = self.estimated, self.stated
        ratio = {name: getattr(est, attr) / getattr(st, attr) if getattr(st, attr) > 0
                 else float("nan") for name, attr in zip(COMPONENTS, _ATTRS)}
        return {"stated": st.to_dict(), "estimated": est.to_dict(),
                "ratio_sensor": ratio["sensor"],
                "ratio_robot_position": ratio["robot_position"],
                "ratio_robot_orientation": ratio["robot_orientation"],
                "z": dict(self.z), "disagree": list(self.disagree), "agrees": self.agrees,
                **({"one_sigma_noise": self.raised().to_dict()} if self.agrees else {})}

    def warning(self) -> str | None:
        """The sentence for a statement the residuals disagree with (None when they agree)."""
        if self.agrees:
            return None
        words = {name: "optimistic" if self.z[name] > 0 else "pessimistic"
                 for name in self.disagree}         # (rejecting good points: optimistic)
        mixed = len(set(words.values())) > 1
        parts = []
        for name in self.disagree:
            if name == "rejects":
                parts.append(f"it would reject {self.z[name]:.0%} of the points the residuals' "
                             "own noise keeps")
                continue
            how = f"{words[name]}, " if mixed else ""
            how += f"{abs(self.z[name]):.1f} standard errors"
            if name == "scale":
                total = np.hypot(self.stated.sensor_m, self.stated.robot_position_m)
                said = total * np.sqrt(max(self.variance_ratio[name], 0.0))
                parts.append(f"in all {mm(total, 4)} stated, the residuals say {mm(said, 4)} "
                             f"({how})")
                continue
            attr = _ATTRS[COMPONENTS.index(name)]
            def fmt(v: float) -> str:
                return deg(v, 5) if name == "robot_orientation" else mm(v, 4)
            parts.append(f"{name.replace('_', ' ')} {fmt(getattr(self.stated, attr))} stated, the "
                         f"residuals say {fmt(getattr(self.estimated, attr))} ({how})")
        verdict = "wrong" if mixed else next(iter(words.values()))
        return f"{WARNINGS[0]} is {verdict}: {'; '.join(parts)}; the estimate is used"


def check_stated(problem: Problem, batch: Batch, fit: LocalFit, model: LocalFit) -> NoiseCheck:
    """The noise ``fit`` is weighted with (the header's) tested on its residuals on ``batch``,
    over the points the per-pose model's fit ``model`` (its noise estimated) keeps: a
    statement too small would otherwise reject whole good poses and then agree with what is
    left. A component disagrees when the test puts it more than ``NOISE_Z`` standard errors
    from its statement and the estimate a factor ``NOISE_FACTOR`` from it the same way (a
    large data set tells a few per cent, which is not a wrong data sheet); the statement
    disagrees too when under it more than ``LOST_SHARE`` of the points the estimate keeps
    would be rejected (``z["rejects"]``: that share)."""
    stated, estimated = fit.noise, model.noise
    lin = fit.linearization(problem, batch)
    keep = (model.weights > 0) & batch.mask
    Z1, counts = lin.grams(keep.astype(float)), keep.sum(axis=1)
    z: dict = {}
    ratio: dict = {}
    split = gls.minque_step(Z1, counts, lin.P, stated)
    if split is not None:
        theta, se = split
        theta0 = np.array([getattr(stated, a) for a in _ATTRS]) ** 2
        for name, attr, t, t0, e in zip(COMPONENTS, _ATTRS, theta, theta0, se):
            # positive: the residuals say more noise (the statement is optimistic)
            z[name] = _skew_free_z(t / t0, 2.0 * (t0 / e) ** 2) \
                if np.isfinite(e) and e > 0 and t0 > 0 else None
            # how far: the estimate's (one step from a wrong statement misplaces noise between
            # components that the poses tell apart only weakly)
            ratio[name] = float((getattr(estimated, attr) / getattr(stated, attr)) ** 2) \
                if t0 > 0 else float("nan")
    r2, dof = gls.stated_scale(Z1, counts, lin.P, stated, problem.n_params)
    if split is None or z["sensor"] is None or z["robot_position"] is None:
        # one common scale where the sensor and the robot's position cannot be told apart (one
        # point a pose): the parts are not judged one by one
        z, ratio = {"scale": _scale_z(r2, dof)}, {"scale": r2}
    lo, hi = NOISE_FACTOR ** -2, NOISE_FACTOR ** 2
    disagree = [name for name, v in z.items() if v is not None and abs(v) > NOISE_Z
                and (ratio[name] > hi if v > 0 else ratio[name] < lo)]
    kept = int(keep.sum())
    lost = kept - int(((fit.weights > 0) & keep).sum())
    if kept and lost > LOST_SHARE * kept:
        z["rejects"] = lost / kept
        disagree.append("rejects")
    return NoiseCheck(stated, estimated, z, ratio, disagree, r2)


def _skew_free_z(ratio: float, dof: float) -> float | None:
    """A variance ratio ``ratio`` (estimated over stated) with ``dof`` degrees of freedom as a
    standard normal deviate. Above 1 from its chi-square tail, ``P(chi2_dof > dof * ratio)``:
    with a few degrees of freedom the ratio is skewed, and the plain ``(ratio - 1) /
    sqrt(2 / dof)`` called a true robot position optimistic in 2 % of 6-pose data sets. Below
    1 the plain form: the one-step estimate is a difference of quadratic forms that can fall to
    0 and below, where a chi-square tail would call a true statement pessimistic. Below
    ``MIN_TAIL_DOF`` (a part the poses barely see, such as a stripe's robot orientation) the
    plain form too: a chi-square of so few degrees of freedom is no model of it (a robot
    orientation stated 15 times too small scored 3.1 on that tail, 14 in the plain form, and
    true statements at most 2-4)."""
    if not (np.isfinite(ratio) and np.isfinite(dof)) or dof <= 0:
        return None
    if ratio < 1.0 or dof < MIN_TAIL_DOF:
        return float((ratio - 1.0) * np.sqrt(dof / 2.0))
    return max(_upper_normal_quantile(_chi2_sf(dof * ratio, dof)), 0.0)


def _scale_z(ratio: float, dof: float) -> float | None:
    """The common scale's ``ratio`` (a sum of squares over its expectation, never below 0) as
    a standard normal deviate, from its chi-square tail on either side: below 1 the plain form
    can never pass ``NOISE_Z`` on fewer than ``2 NOISE_Z^2`` (24.5) degrees of freedom, and a
    point sensor's statement 10-30 times too large was never called pessimistic (its one-sigma
    3-30 times too large; an outside audit)."""
    if not (np.isfinite(ratio) and np.isfinite(dof)) or dof < MIN_TAIL_DOF or ratio >= 1.0:
        return _skew_free_z(ratio, dof)
    return -max(_upper_normal_quantile(_chi2_cdf(dof * max(ratio, 0.0), dof)), 0.0)


def _chi2_cdf(x: float, k: float) -> float:
    """``P(chi2_k <= x)``, by the series of the lower incomplete gamma where it converges
    fast (accurate in the far lower tail), else ``1 - _chi2_sf``."""
    a, y = 0.5 * k, 0.5 * x
    if y <= 0.0:
        return 0.0
    if y >= a + 1.0:
        return 1.0 - _chi2_sf(x, k)
    return min(max(_lower_gamma_series(a, y), 0.0), 1.0)


def _lower_gamma_series(a: float, y: float) -> float:
    """The regularised lower incomplete gamma ``P(a, y)`` by its series (``y < a + 1``)."""
    front = math.exp(-y + a * math.log(y) - math.lgamma(a))
    term = total = 1.0 / a
    n = a
    for _ in range(1000):
        n += 1.0
        term *= y / n
        total += term
        if abs(term) < abs(total) * 1e-15:
            break
    return front * total


def _chi2_sf(x: float, k: float) -> float:
    """``P(chi2_k > x)``: the regularised upper incomplete gamma ``Q(k/2, x/2)``, by its series
    below ``a + 1`` and its continued fraction above (Lentz)."""
    a, y = 0.5 * k, 0.5 * x
    if y <= 0.0:
        return 1.0
    if y < a + 1.0:
        return min(max(1.0 - _lower_gamma_series(a, y), 0.0), 1.0)
    front = math.exp(-y + a * math.log(y) - math.lgamma(a))
    tiny = 1e-300
    b = y + 1.0 - a
    c, d = 1.0 / tiny, 1.0 / b
    h = d
    for i in range(1, 1000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        h *= d * c
        if abs(d * c - 1.0) < 1e-15:
            break
    return min(max(front * h, 0.0), 1.0)


def _upper_normal_quantile(p: float) -> float:
    """``z`` with ``P(N(0, 1) > z) = p`` (Newton on ``erfc``)."""
    p = min(max(p, 1e-300), 1.0 - 1e-16)
    z = math.sqrt(-2.0 * math.log(p)) if p < 0.5 else 0.0
    for _ in range(50):
        f = 0.5 * math.erfc(z / math.sqrt(2.0)) - p
        step = f / (math.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi))
        z += step
        if abs(step) < 1e-12 * max(1.0, abs(z)):
            break
    return z


def estimate_degrees_of_freedom(problem: Problem, batch: Batch, fit: LocalFit,
                                at: NoiseModel | None = None) -> float:
    """The degrees of freedom behind ``fit``'s noise estimate: its robot position variance's
    (Satterthwaite, ``2 theta^2 / var(theta)`` with the variance at the estimate, or at ``at``),
    or, where the data estimate one common scale (one point a pose), the residuals' less the
    parameters."""
    noise = at or fit.noise
    lin = fit.linearization(problem, batch)
    Z1, counts = inlier_grams(batch, lin, fit.noise)
    split = gls.minque_step(Z1, counts, lin.P, noise)
    if split is None or not np.isfinite(split[1][0]) or not np.isfinite(split[1][1]) \
            or split[1][1] <= 0:
        return max(float(np.sum(counts)) - problem.n_params, 0.0)
    return float(2.0 * noise.robot_position_m ** 4 / split[1][1] ** 2)


def typical_arm_floor(problem: Problem, batch: Batch, fit: LocalFit,
                      dof: float) -> tuple[NoiseModel, float] | None:
    """(``fit``'s noise with at least a typical arm's robot part, ``TYPICAL_ROBOT``, the
    degrees of freedom that arm's would be estimated with here) when the estimate rests on
    fewer than ``MIN_NOISE_DOF`` (``dof``), is below that arm's, and the data cannot tell that
    arm's either; else None. A point sensor's robot part is a floor of its own (one reading a
    pose). With 6 poses of a stripe a robot part estimated as none (81 degrees of freedom were
    reported: the points' less the parameters) or near none left the one-sigma to the sensor's
    noise alone, 4-10 times too small."""
    n = fit.noise
    # (a robot part of none has no Satterthwaite figure of its own: ``dof`` is then the
    # points' less the parameters, which says nothing of it)
    if problem.sensor_kind == "point" or (dof >= MIN_NOISE_DOF and not n.plain):
        return None
    floor = NoiseModel(n.sensor_m, max(n.robot_position_m, TYPICAL_ROBOT[0]),
                       max(n.robot_orientation_rad, TYPICAL_ROBOT[1]))
    if floor == n:
        return None
    dof_floor = estimate_degrees_of_freedom(problem, batch, fit, at=floor)
    return (floor, dof_floor) if dof_floor < MIN_NOISE_DOF else None


def few_degrees_warning(n_poses: int, dof: float | None,
                        floored: bool = False) -> str | None:
    """The sentence for a noise estimated on fewer than ``MIN_NOISE_DOF`` degrees of freedom
    (None otherwise); ``floored``: the robot's part was raised to a typical arm's
    (``typical_arm_floor``)."""
    if dof is None or dof >= MIN_NOISE_DOF:
        return None
    if floored:
        said = (f"{WARNINGS[1]} {n_poses} poses, and the robot's part came out below a typical "
                f"arm's ({TYPICAL_ROBOT[0] * 1e3:.2f} mm / {np.degrees(TYPICAL_ROBOT[1]):.4f} "
                f"deg), which they cannot tell apart (about {dof:.1f} degrees of freedom): the "
                "result is weighted and its one-sigma given under at least that arm's noise, "
                "which holds only if the arm is no worse")
    else:
        said = f"{WARNINGS[1]} {n_poses} poses with about {dof:.1f} degrees of freedom"
    return (f"{said}: the one-sigma may be several times too small; state the robot's and "
            "the sensor's noise in the header (their data sheets) or record more poses")
