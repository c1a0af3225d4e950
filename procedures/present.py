"""Showing a plan and a result to a person (mm and degrees, with units), and judging a result
against the cell's tolerances.

A result is the spec's result dictionary (``SolveResult.to_spec_dict()``): ``std.position`` in
m along the parent frame's axes, ``std.orientation`` in rad about the sensor's own axes; a
``None`` component is held or unobservable.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from rich.table import Table

from cellcal import frames, tour
from cellcal.config import CellConfig, TolerancesConfig
from cellcal.formatting import deg, mm
from cellcal.geometry import Pose
from cellcal.paths import PathRules
from cellcal.planning import Plan


def plan_envelope(plan: Plan) -> dict:
    """Flange position box (m) and largest tilt from the home orientation (rad) of a plan."""
    P = np.array([p.T_base_flange.t for p in plan.poses])
    R0 = plan.home.T_base_flange.R
    tilts = [float(np.linalg.norm(Pose(R0.T @ p.T_base_flange.R, np.zeros(3)).log()[3:]))
             for p in plan.poses]
    return {"min": P.min(axis=0), "max": P.max(axis=0), "max_rotation": max(tilts, default=0.0)}


def plan_table(plan: Plan, cell: CellConfig, title: str = "Plan") -> Table:
    env = plan_envelope(plan)
    t = Table(title=title, show_header=False)
    t.add_column("what")
    t.add_column("value")
    t.add_row("poses", str(len(plan.poses)))
    t.add_row("predicted one-sigma, position",
              ", ".join(mm(v) for v in plan.predicted_std_position))
    t.add_row("predicted one-sigma, orientation",
              ", ".join(deg(v) for v in plan.predicted_std_orientation))
    for u in plan.unobservable:
        t.add_row("predicted unobservable", u.text)
    if plan.candidates:
        why = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in plan.rejected.items() if v)
        t.add_row("candidates", f"{plan.candidates} generated"
                                + (f", rejected: {why}" if why else ""))
    if not plan.target_met:
        t.add_row("target accuracy", "not reached with this many poses")
    lo, hi = env["min"], env["max"]
    t.add_row("flange envelope (base frame)",
              "  ".join(f"{a} {lo[i] * 1000:.1f}..{hi[i] * 1000:.1f} mm"
                        for i, a in enumerate("xyz")))
    t.add_row("largest rotation from home", deg(env["max_rotation"], 1))
    lim = cell.limits
    qs = [p.q for p in plan.poses]
    if qs and plan.home.q is not None and all(q is not None for q in qs):
        t.add_row("time of the run", tour.plan_time(
            plan.home.q, np.array(qs), lim.joint_speed_rad_s, lim.joint_accel_rad_s2,
            cell.robot.settle_packets, cell.sensor.averaging).text())
    sensor = PathRules.from_limits(lim).sensor_speed_m_s
    t.add_row("max speed", f"{lim.speed_m_s * 1000:.0f} mm/s linear, "
                           f"{np.degrees(lim.joint_speed_rad_s):.0f} deg/s per joint, the "
                           f"sensor at most {sensor * 1000:.0f} mm/s (the flange may be faster "
                           "on joint moves)")
    return t


@dataclass
class Judgement:
    ok: bool
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


#: the largest share of points a run may leave out as outliers (calibrate and verify alike)
MAX_OUTLIER_SHARE = 0.05


@dataclass(frozen=True)
class PointFit:
    """How well points fit a surface: ``rms_all`` over every point, ``rms_inliers`` and
    ``max_abs_inliers`` over the points not left out as outliers (m)."""

    points: int
    poses: int
    outliers: int
    rms_all: float
    rms_inliers: float
    max_abs_inliers: float

    @property
    def share_out(self) -> float:
        return self.outliers / self.points if self.points else 0.0

    @staticmethod
    def of(errors: list, inlier_mask: np.ndarray) -> "PointFit":
        """From per-pose signed distances (m) and the inlier mask over all of them."""
        allp = np.concatenate([np.asarray(e, dtype=float).reshape(-1) for e in errors]) \
            if errors else np.zeros(0)
        keep = np.asarray(inlier_mask, dtype=bool)
        kept = allp[keep]
        return PointFit(int(allp.size), sum(1 for e in errors if len(e)), int((~keep).sum()),
                        float(np.sqrt(np.mean(allp ** 2))) if allp.size else float("nan"),
                        float(np.sqrt(np.mean(kept ** 2))) if kept.size else float("nan"),
                        float(np.max(np.abs(kept))) if kept.size else float("nan"))


def fit_problems(fit: PointFit, rms_mm: float, max_mm: Optional[float] = None) -> list[str]:
    """The one judgement of a fit: rms of the inliers within ``rms_mm``, the largest inlier
    error within ``max_mm`` (when given), at most ``MAX_OUTLIER_SHARE`` of the points out."""
    problems = []
    if not fit.rms_inliers * 1000.0 <= rms_mm:
        problems.append(f"rms (inliers) {mm(fit.rms_inliers, 4)} exceeds {rms_mm:g} mm")
    if max_mm is not None and not fit.max_abs_inliers * 1000.0 <= max_mm:
        problems.append(f"largest error {mm(fit.max_abs_inliers, 4)} exceeds {max_mm:g} mm")
    if fit.share_out > MAX_OUTLIER_SHARE:
        problems.append(f"{fit.share_out:.1%} of the points are outliers (at most "
                        f"{MAX_OUTLIER_SHARE:.0%} allowed)")
    return problems


def fit_rows(fit: PointFit, rms_mm: float, max_mm: Optional[float] = None
             ) -> list[tuple[str, str]]:
    """The fit's rows, both rms labelled, for the console and the report."""
    rows = [("points", f"{fit.points} from {fit.poses} poses"),
            ("outliers left out", f"{fit.outliers} ({fit.share_out:.1%}, at most "
                                  f"{MAX_OUTLIER_SHARE:.0%} allowed)"),
            ("rms point-to-surface error, inliers", f"{mm(fit.rms_inliers, 4)} "
                                                    f"(tolerance {rms_mm:g} mm)"),
            ("rms point-to-surface error, all points", mm(fit.rms_all, 4))]
    rows.append(("largest error, inliers", mm(fit.max_abs_inliers, 4)
                 + (f" (tolerance {max_mm:g} mm)" if max_mm is not None else "")))
    return rows


def expected_unobservable(direction: dict, sensor_kind: str) -> bool:
    """A point sensor cannot see a rotation about its own beam (the sensor's z axis)."""
    if sensor_kind != "point":
        return False
    o = np.asarray(direction.get("orientation", [0, 0, 0]), dtype=float)
    p = np.asarray(direction.get("position", [0, 0, 0]), dtype=float)
    return abs(o[2]) > 0.99 and float(np.linalg.norm(p)) < 0.2


def judge(res: dict, tol: TolerancesConfig, sensor_kind: str,
          fit: Optional[PointFit] = None) -> Judgement:
    """Is ``res`` good enough to write back? Every reason it is not is listed. With ``fit``
    (the residuals of the solve) the fit is judged by ``fit_problems`` (rms of the inliers
    within ``tolerances.rms_mm``, at most ``MAX_OUTLIER_SHARE`` outliers), as verify judges."""
    j = Judgement(True)
    if not res.get("converged", False):
        j.problems.append("the solve did not converge")
    for d in res.get("unobservable", []) or []:
        if expected_unobservable(d, sensor_kind):
            j.notes.append("rotation about the beam is not determined (expected for a point "
                           "sensor); it stays at its first guess")
        else:
            j.problems.append(f"unobservable: {d.get('text', d)}")
    if res.get("ambiguous"):
        j.problems.append(res["ambiguous"])
    if res.get("clutter"):
        j.problems.append(res["clutter"])
    radius = res.get("radius_check") or {}
    if res.get("failure") and not radius.get("wrong"):
        j.problems.append(res["failure"])
    if radius.get("wrong"):
        j.problems.append(f"the sphere's radius looks wrong: the points fit "
                          f"{radius['fitted_m'] * 1e3:.3f} mm, not the stated "
                          f"{radius['stated_m'] * 1e3:.3f} mm")
    # the tolerances are judged on the larger of the model and the empirical (jackknife)
    # one-sigma: real arms have errors no noise model holds
    std = res.get("std_larger") or res.get("std") or {}
    which = "one-sigma (larger of model and jackknife)" if res.get("std_larger") else "one-sigma"
    for i, s in enumerate(std.get("position") or [None] * 3):
        if s is not None and s * 1000.0 > tol.position_std_mm:
            j.problems.append(f"position {which} along {'xyz'[i]} {mm(s)} exceeds "
                              f"{tol.position_std_mm:g} mm")
    for i, s in enumerate(std.get("orientation") or [None] * 3):
        if s is not None and np.degrees(s) > tol.orientation_std_deg:
            j.problems.append(f"orientation {which} about {'xyz'[i]} {deg(s)} exceeds "
                              f"{tol.orientation_std_deg:g} deg")
    if fit is not None:
        j.problems += fit_problems(fit, tol.rms_mm)
    else:
        rms = res.get("rms")
        if rms is not None and rms * 1000.0 > tol.rms_mm:
            j.problems.append(f"rms {mm(rms)} exceeds {tol.rms_mm:g} mm")
    j.ok = not j.problems
    return j


def result_rows(res: dict, mount: str, fit: Optional[list[tuple[str, str]]] = None
                ) -> list[tuple[str, str]]:
    """(name, value) rows of a result for the console and the report; ``fit`` (``fit_rows``)
    replaces the solver's own rms, largest residual and outlier rows."""
    T = Pose.from_ur(res["sensor_pose"])
    frame = frames.tool_frame_name(mount)
    std = res.get("std") or {}
    sp = std.get("position") or [None] * 3
    so = std.get("orientation") or [None] * 3
    rpy = np.degrees(T.as_rpy())
    rows = [(f"{frame} position", ", ".join(f"{a} {T.t[i] * 1000:.3f} mm ± {mm(sp[i])}"
                                            for i, a in enumerate("xyz"))),
            (f"{frame} rotation vector", ", ".join(deg(v) for v in T.as_ur()[3:])),
            (f"{frame} RPY", ", ".join(f"{n} {v:.4f} deg" for n, v in
                                       zip(("roll", "pitch", "yaw"), rpy))),
            ("orientation one-sigma (sensor x, y, z)", ", ".join(deg(v) for v in so)),
            *_empirical_rows(res),
            *(fit if fit is not None else [
                ("rms of residuals", mm(res.get("rms"), 4)),
                ("largest residual", mm(res.get("max_abs"), 4)),
                ("outliers", str(res.get("outliers", 0)))]),
            ("converged", f"{res.get('converged')} after {res.get('iterations')} iterations")]
    ref = res.get("reference") or {}
    if ref.get("kind") == "plane":
        n = ref["normal"]
        rows.append(("reference plane", f"normal [{n[0]:.5f}, {n[1]:.5f}, {n[2]:.5f}], "
                                        f"offset {ref['offset'] * 1000:.3f} mm"))
    elif ref.get("kind") == "sphere":
        c = np.asarray(ref["center"]) * 1000
        rows.append(("reference sphere", f"centre [{c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}] mm, "
                                         f"radius {ref['radius'] * 1000:.3f} mm"))
    for d in res.get("unobservable", []) or []:
        rows.append(("unobservable", str(d.get("text", d))))
    return rows


def _empirical_rows(res: dict) -> list[tuple[str, str]]:
    """The jackknife one-sigma beside the model's (above: ``±``), when the solve made one, and
    the solver's warnings (a noise model that does not explain the residuals, clutter, ...)."""
    emp = res.get("std_empirical") or {}
    rows = []
    if emp:
        p, o = emp.get("position") or [None] * 3, emp.get("orientation") or [None] * 3
        rows.append(("jackknife one-sigma, position", ", ".join(mm(v) for v in p)))
        rows.append(("jackknife one-sigma, orientation", ", ".join(deg(v) for v in o)))
    rows += [("warning", str(w)) for w in res.get("warnings") or []]
    return rows


def rows_table(rows: list[tuple[str, str]], title: str) -> Table:
    t = Table(title=title, show_header=False)
    t.add_column("what")
    t.add_column("value")
    for k, v in rows:
        t.add_row(k, v)
    return t
