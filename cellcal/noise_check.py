"""The header's noise checked against the residuals.

Each variance the header states (sensor, robot position, robot orientation) is put in standard
errors from the statement by a score test at the stated noise (``gls.minque_step``): the
standard errors are the ones the statement itself implies, so a variance that a few poses happen
to underestimate is not called wrong for it. Data that cannot separate the components (one point
a pose) test one common scale (``gls.stated_scale_z``). When every tested component agrees, the
stated noise is the per-pose model's; otherwise the estimate is, and a warning names what
disagrees and which way. Units: m and rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cellcal import gls
from cellcal.local_fit import LocalFit, inlier_grams
from cellcal.model import Batch, Problem
from cellcal.noise import NoiseModel

NOISE_Z = 3.5       # a component this many standard errors ...
NOISE_FACTOR = 1.5  # ... and this factor (one-sigma) from its statement disagrees
COMPONENTS = ("sensor", "robot_position", "robot_orientation")
_ATTRS = ("sensor_m", "robot_position_m", "robot_orientation_rad")


@dataclass
class NoiseCheck:
    stated: NoiseModel
    estimated: NoiseModel     # the per-pose model's estimate
    z: dict                   # component (or "scale") -> standard errors from the statement
    variance_ratio: dict      # component -> the estimate over the statement (variances)
    disagree: list            # the components that disagree

    @property
    def agrees(self) -> bool:
        return not self.disagree

    def to_dict(self) -> dict:
        est, st = self.estimated, self.stated
        ratio = {name: getattr(est, attr) / getattr(st, attr) if getattr(st, attr) > 0
                 else float("nan") for name, attr in zip(COMPONENTS, _ATTRS)}
        return {"stated": st.to_dict(), "estimated": est.to_dict(),
                "ratio_sensor": ratio["sensor"],
                "ratio_robot_position": ratio["robot_position"],
                "ratio_robot_orientation": ratio["robot_orientation"],
                "z": dict(self.z), "disagree": list(self.disagree), "agrees": self.agrees}

    def warning(self) -> str | None:
        """The sentence for a statement the residuals disagree with (None when they agree)."""
        if self.agrees:
            return None
        words = {name: "optimistic" if self.z[name] > 0 else "pessimistic"
                 for name in self.disagree}
        mixed = len(set(words.values())) > 1
        parts = []
        for name in self.disagree:
            how = f"{words[name]}, " if mixed else ""
            how += f"{abs(self.z[name]):.1f} standard errors"
            if name == "scale":
                total = np.hypot(self.stated.sensor_m, self.stated.robot_position_m)
                said = total * np.sqrt(max(self.variance_ratio[name], 0.0))
                parts.append(f"in all {_mm(total)} stated, the residuals say {_mm(said)} ({how})")
                continue
            attr = _ATTRS[COMPONENTS.index(name)]
            fmt = _deg if name == "robot_orientation" else _mm
            parts.append(f"{name.replace('_', ' ')} {fmt(getattr(self.stated, attr))} stated, the "
                         f"residuals say {fmt(getattr(self.estimated, attr))} ({how})")
        verdict = "wrong" if mixed else next(iter(words.values()))
        return f"the header's noise is {verdict}: {'; '.join(parts)}; the estimate is used"


def _mm(v: float) -> str:
    return f"{v * 1e3:.4f} mm"


def _deg(v: float) -> str:
    return f"{np.degrees(v):.5f} deg"


def check_stated(problem: Problem, batch: Batch, fit: LocalFit,
                 estimated: NoiseModel) -> NoiseCheck:
    """The noise ``fit`` is weighted with (the header's) tested on its residuals on ``batch``;
    ``estimated``: the per-pose model's estimate. A component disagrees when the test puts it
    more than ``NOISE_Z`` standard errors from its statement and the estimate a factor
    ``NOISE_FACTOR`` from it the same way (a large data set tells a few per cent, which is not
    a wrong data sheet)."""
    stated = fit.noise
    lin = fit.linearization(problem, batch)
    Z1, counts = inlier_grams(batch, lin, stated)
    z: dict = {}
    ratio: dict = {}
    split = gls.minque_step(Z1, counts, lin.P, stated)
    if split is not None:
        theta, se = split
        theta0 = np.array([getattr(stated, a) for a in _ATTRS]) ** 2
        for name, attr, t, t0, e in zip(COMPONENTS, _ATTRS, theta, theta0, se):
            # positive: the residuals say more noise (the statement is optimistic)
            z[name] = float((t - t0) / e) if np.isfinite(e) and e > 0 else None
            # how far: the estimate's (one step from a wrong statement misplaces noise between
            # components that the poses tell apart only weakly)
            ratio[name] = float((getattr(estimated, attr) / getattr(stated, attr)) ** 2) \
                if t0 > 0 else float("nan")
    if split is None or z["sensor"] is None or z["robot_position"] is None:
        # one common scale where the sensor and the robot's position cannot be told apart (one
        # point a pose): the parts are not judged one by one
        v, r2 = gls.stated_scale_z(Z1, counts, lin.P, stated, problem.n_params)
        z, ratio = {"scale": float(v) if np.isfinite(v) else None}, {"scale": r2}
    lo, hi = NOISE_FACTOR ** -2, NOISE_FACTOR ** 2
    disagree = [name for name, v in z.items() if v is not None and abs(v) > NOISE_Z
                and (ratio[name] > hi if v > 0 else ratio[name] < lo)]
    return NoiseCheck(stated, estimated, z, ratio, disagree)


def estimate_degrees_of_freedom(problem: Problem, batch: Batch, fit: LocalFit) -> float:
    """The degrees of freedom behind ``fit``'s noise estimate: its robot position variance's
    (Satterthwaite, ``2 theta^2 / var(theta)`` with the variance at the estimate), or, where
    the data estimate one common scale (one point a pose), the residuals' less the
    parameters."""
    noise = fit.noise
    lin = fit.linearization(problem, batch)
    Z1, counts = inlier_grams(batch, lin, noise)
    split = gls.minque_step(Z1, counts, lin.P, noise)
    if split is None or not np.isfinite(split[1][0]) or not np.isfinite(split[1][1]) \
            or split[1][1] <= 0:
        return max(float(np.sum(counts)) - problem.n_params, 0.0)
    return float(2.0 * noise.robot_position_m ** 4 / split[1][1] ** 2)
