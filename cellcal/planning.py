"""Pose plans that excite all six degrees of freedom, checked before anything moves.

From the home pose, candidates are made by moving the sensor relative to the reference about
the *pivot* (the centroid of the points the sensor sees at home, nominal values):

    T_carrier_sensor = T_carrier_sensor_home @ Tr(c) @ Rot @ Tr(-c - [u, v, ds])

``Rot = exp([a, b, 0]) @ Rz(roll)``: tilts about the sensor's x and y axes (|[a, b]| up to
``plan.tilt_deg``) and a roll about its z axis (up to ``plan.roll_deg``); ``ds`` changes the
standoff (up to ``plan.standoff_m``) and ``[u, v]`` moves the pivot across the field of view.
The carrier is the frame holding the reference: base for ``mount: flange`` (the flange follows
the sensor), flange for ``mount: cell`` (the flange moves the reference in front of the fixed
sensor).

Every candidate goes through the checks in this order and is counted under the first it fails
(``Plan.rejected``): ``unreachable`` (no IK branch), ``joint_limits``, ``singularity``
(``UrArm.manipulability`` below ``limits.min_singularity``), ``workspace`` (flange position
outside ``limits.workspace``), ``out_of_range`` (fewer than ``MIN_POINTS[kind]`` rays hit the
nominal reference with a depth inside the measuring range shrunk by ``RANGE_MARGIN_M``; on a
sphere such a ray must also hit the sphere shrunk by ``RIM_MARGIN_M``, so that a truth a few mm
off the nominal still gives the points).

Each accepted candidate gets its information matrix over the solver's parameters, computed by
the solver's own code (``cellcal.model``, ``cellcal.gls``: sensor position m, orientation rad
about the sensor axes, then the free reference parameters) from the ideal points at the nominal values and the noise model of the
config (sensor noise reduced by ``sqrt(averaging)``, the robot repeatability correlated over a
pose's points), ``H_k = J^T Sigma^-1 J``; information adds over poses. Poses are then chosen
greedily (criteria ``CRITERIA``, computed within the subspace the whole pool can observe):
``D`` maximises ``log det`` of the total information, ``Ds`` that of the sensor pose's marginal,
``A`` minimises the trace and ``E`` the largest eigenvalue of the sensor pose's covariance
scaled by the targets. The default selection (``cellcal.design.select_fewest``) finds the fewest
poses whose prediction meets ``plan.target_std_mm`` / ``target_std_deg`` shrunk by
``plan.margin`` (default 15 %: the plan promises at most 0.85 x the target), exchanging until
it converges (no capped budget; ``plan.time_budget_s`` is only a safety deadline); the other
criteria run a plain greedy to the same targets. Components in ``plan.hold`` (or a dataset's
``hold``) are not freed and not designed for; what the sensor kind cannot see (a point
sensor's rotation about its beam, ``blind``) is named, not a failure. The noise designed for
is ``cellcal.plan_noise.design_noise`` (the data sheet, or an empirical robot error). The chosen
poses are ordered to keep the tour short (``cellcal.tour.order_poses``: move time at the
cell's joint speed and acceleration).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from cellcal.cell import noise_model, start_reference, start_tool_pose
from cellcal.config import CellConfig
from cellcal.dataset import Header
from cellcal.errors import PlanError
from cellcal.geometry import Pose
from cellcal.kinematics import SEED_Q, UrArm
from cellcal import design, frames, gls, tour
from cellcal.plan_noise import RobotError, design_noise
from cellcal.linearization import DenseLinearization
from cellcal.model import Batch, Problem, State
from cellcal.noise import NoiseModel
from cellcal.observability import Observability
from cellcal.references import Reference, Sphere
from cellcal.sensor_geometry import Rays, ideal_points_batch, sensor_rays

__all__ = ["PlannedPose", "Plan", "CandidatePool", "plan", "build_pool", "select_greedy",
           "resolve_home", "noise_model", "CHECKS", "MIN_POINTS", "blind",
           "targets_with_margin"]

CHECKS = ("unreachable", "joint_limits", "singularity", "workspace", "out_of_range")
CRITERIA = ("D", "Ds", "A", "E")
MIN_POINTS = {"point": 1, "stripe": 3, "cloud": 6}
RANGE_MARGIN_M = 0.005
RIM_MARGIN_M = 0.005
SPHERE_USE = 0.8         # share of a sphere's radius the pivot is moved off its crown
FOV_USE = 0.7            # share of the half field of view the pivot is moved across


@dataclass(frozen=True)
class PlannedPose:
    """One pose of a plan: ``T_base_flange`` and the joints ``q`` (rad) that reach it (``None``:
    a linear move). ``id`` is its index in the plan, the dataset sample's ``id``; home is -1."""

    id: int
    T_base_flange: Pose
    q: Optional[np.ndarray] = None

    def to_dict(self) -> dict:
        d: dict = {"id": self.id, "flange": [float(x) for x in self.T_base_flange.as_ur()]}
        if self.q is not None:
            d["q"] = [float(x) for x in self.q]
        return d

    @staticmethod
    def from_dict(d: dict) -> "PlannedPose":
        """From ``to_dict``'s object; raises KeyError/ValueError/TypeError on a bad one."""
        q = d.get("q")
        return PlannedPose(int(d["id"]), Pose.from_ur([float(x) for x in d["flange"]]),
                           None if q is None else np.asarray(q, dtype=float).reshape(6))


@dataclass(frozen=True)
class PlannedDirection:
    """An unobservable direction read back from a plan file (``text`` in words)."""

    position: list
    orientation: list
    text: str

    def to_dict(self) -> dict:
        return {"position": self.position, "orientation": self.orientation, "text": self.text}


@dataclass
class Plan:
    """A checked plan and its predicted one-sigma (m, rad; ``None`` where undetermined).

    The one plan type: ``cellcal plan`` writes it, ``cellcal calibrate`` / ``verify`` run it
    (``cellcal.planfile`` keeps it in a file with a header)."""

    poses: list[PlannedPose]
    predicted_std_position: list
    predicted_std_orientation: list
    unobservable: list                       # cellcal.observability.Direction (``.text``)
    rejected: dict[str, int]
    candidates: int
    accepted: int
    criterion: str
    target_met: bool
    home: PlannedPose
    observability: Optional[Observability] = field(default=None, repr=False)
    hold: list = field(default_factory=list)   # parts held at their first guess (design, solve)

    def to_dict(self) -> dict:
        """The plan's body (the file's header is added by ``cellcal.planfile``)."""
        return {"home": self.home.to_dict(), "hold": list(self.hold),
                "poses": [p.to_dict() for p in self.poses],
                "predicted_std": {"position": self.predicted_std_position,
                                  "orientation": self.predicted_std_orientation},
                "unobservable": [u.to_dict() for u in self.unobservable],
                "rejected": dict(self.rejected), "candidates": self.candidates,
                "accepted": self.accepted, "criterion": self.criterion,
                "target_met": self.target_met}

    @staticmethod
    def from_dict(d: dict) -> "Plan":
        """From ``to_dict``'s object; raises KeyError/ValueError/TypeError on a bad one."""
        std = d["predicted_std"]
        return Plan([PlannedPose.from_dict(p) for p in d["poses"]], list(std["position"]),
                    list(std["orientation"]),
                    [PlannedDirection(u["position"], u["orientation"], str(u["text"]))
                     for u in d.get("unobservable", [])],
                    {str(k): int(v) for k, v in d["rejected"].items()}, int(d["candidates"]),
                    int(d["accepted"]), str(d["criterion"]), bool(d["target_met"]),
                    PlannedPose.from_dict(d["home"]),
                    hold=[str(h) for h in d.get("hold", [])])


@dataclass
class CandidatePool:
    """The candidates that passed every check, with their per-pose information matrices."""

    T_base_flange: np.ndarray        # (K, 4, 4)
    q: np.ndarray                    # (K, 6)
    information: np.ndarray          # (K, P, P), P = problem.n_params
    n_points: np.ndarray             # (K,) rays in range
    problem: Problem
    rejected: dict[str, int]
    generated: int
    home: PlannedPose


# nominal setup ------------------------------------------------------------------------------

def _nominal(cell: CellConfig) -> tuple[Pose, Reference]:
    """The tool frame and reference a plan is designed around (``cellcal.cell``'s start rule:
    the stored calibrated frame if there is one, else the drawing's)."""
    return start_tool_pose(cell), start_reference(cell)


def hold_for(cell: CellConfig, hold=None) -> list[str]:
    """What is held: the cell's ``plan.hold`` and a dataset's ``hold`` together."""
    return sorted(set(cell.plan.hold) | set(hold or ()))


def problem_for(cell: CellConfig, hold=None) -> Problem:
    sensor_pose, ref = _nominal(cell)
    return Problem.from_header(Header(cell.mount, {"kind": cell.sensor.kind}, ref, sensor_pose,
                                      hold=hold_for(cell, hold)))


def blind(problem: Problem, direction) -> bool:
    """Whether an unobservable direction is one the sensor kind cannot see at all: a point
    sensor's rotation about its beam (the sensor's z axis), nothing else."""
    if problem.sensor_kind != "point":
        return False
    return abs(float(direction.orientation[2])) > 0.99


def resolve_home(cell: CellConfig, arm: Optional[UrArm] = None,
                 T_base_flange_home: Optional[Pose] = None, q_home=None) -> PlannedPose:
    """The home pose (id -1): the given joints ``q_home`` (a jogged pose: with its flange
    ``T_base_flange_home`` when read from the robot, else by fk), else a given flange pose, else
    the config's ``home.q`` (fk gives the flange) or ``home.flange`` (ik nearest ``SEED_Q``).
    Raises ``PlanError`` naming the pose when the arm cannot reach it within its limits."""
    if arm is None:
        try:
            arm = UrArm(cell.robot.model)
        except ValueError as e:
            raise PlanError(f"robot.model: {e}") from None
    if q_home is not None:
        q = np.asarray(q_home, dtype=float).reshape(6)
        return PlannedPose(-1, arm.fk(q) if T_base_flange_home is None else T_base_flange_home,
                           q)
    if T_base_flange_home is None and cell.home.q is not None:
        q = np.asarray(cell.home.q, dtype=float)
        return PlannedPose(-1, arm.fk(q), q)
    T = T_base_flange_home if T_base_flange_home is not None else Pose.from_ur(cell.home.flange)
    q = arm.ik_nearest(T, np.asarray(SEED_Q))
    if q is None:
        raise PlanError(f"home: the {arm.model_name} cannot reach the home flange pose "
                        f"{np.round(T.as_ur(), 4).tolist()} within its joint limits")
    return PlannedPose(-1, T, q)


def _hits(cell: CellConfig, rays: Rays, ref: Reference, T_cs: np.ndarray):
    """Nominal hits ``(points (K, N, 3), ok (K, N), sure (K, N))``: ``ok`` where the depth is
    inside the range shrunk by ``RANGE_MARGIN_M``; ``sure`` where, on a sphere, the ray also
    hits the sphere shrunk by ``RIM_MARGIN_M`` (so a truth a few mm off still gives the point;
    the visibility check counts these, the information uses every ``ok`` point)."""
    near, far = cell.sensor.range_m
    margin = min(RANGE_MARGIN_M, 0.1 * (far - near))
    T_sc = np.linalg.inv(T_cs)
    pts, ok = ideal_points_batch(rays, ref, T_sc, (near + margin, far - margin))
    sure = ok
    if isinstance(ref, Sphere):
        inner = Sphere(ref.center, ref.radius - min(RIM_MARGIN_M, 0.3 * ref.radius))
        sure = ok & ideal_points_batch(rays, inner, T_sc, (0.0, np.inf))[1]
    return pts, ok, sure


# candidates ---------------------------------------------------------------------------------

def _motions(cell: CellConfig, pivot: np.ndarray, ref: Reference, n: int,
             rng: np.random.Generator) -> np.ndarray:
    """(n, 4, 4) relative motions M of the sensor (see the module doc)."""
    p = cell.plan
    tilt, roll = np.radians(p.tilt_deg), np.radians(p.roll_deg)
    r = tilt * np.sqrt(rng.random(n))
    phi = rng.uniform(0, 2 * np.pi, n)
    gamma = rng.uniform(-roll, roll, n)
    ds = rng.uniform(-p.standoff_m, p.standoff_m, n)
    depth = max(float(pivot[2]), 1e-3)
    kind = cell.sensor.kind
    half = np.radians(cell.sensor.fov_deg) / 2.0
    across = FOV_USE * depth * np.tan(half)
    small = SPHERE_USE * ref.radius if ref.kind == "sphere" else 0.05
    u_max = {"point": small, "stripe": across, "cloud": across}[kind]
    v_max = {"point": small, "stripe": small if ref.kind == "sphere" else 0.0,
             "cloud": across}[kind]
    u = rng.uniform(-u_max, u_max, n)
    v = rng.uniform(-v_max, v_max, n)
    from scipy.spatial.transform import Rotation

    z = np.zeros(n)
    Rot = (Rotation.from_rotvec(np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1))
           * Rotation.from_rotvec(np.stack([z, z, gamma], axis=1))).as_matrix()
    M = np.tile(np.eye(4), (n, 1, 1))
    M[:, :3, :3] = Rot
    M[:, :3, 3] = pivot - np.einsum("kij,kj->ki", Rot, pivot + np.stack([u, v, ds], axis=1))
    return M


def per_pose_information(problem: Problem, state: State, mount: str, T_bf: np.ndarray,
                         p_s: np.ndarray, mask: np.ndarray, noise: NoiseModel) -> np.ndarray:
    """(K, P, P) information of K poses over the freed parameters: the solver's own model
    (``cellcal.linearization`` grams, ``cellcal.gls.per_pose_information``) at ``state``."""
    K = len(T_bf)
    T_a = frames.T_carrier_parent_batch(mount, T_bf)
    batch = Batch(A_R=T_a[:, :3, :3].copy(), A_t=T_a[:, :3, 3].copy(), p_s=p_s, mask=mask,
                  pose_index=np.arange(K), mount=mount).for_reference(state.reference)
    lin = DenseLinearization(problem, batch, state)
    Z = lin.grams(gls.dinv(batch.mask, np.ones(batch.mask.shape), noise))
    return gls.per_pose_information(Z, problem.n_params, noise)


def build_pool(cell: CellConfig, *, n_candidates: Optional[int] = None,
               T_base_flange_home: Optional[Pose] = None, q_home=None,
               seed: Optional[int] = None, hold=None,
               noise: Optional[NoiseModel] = None, motions=None) -> CandidatePool:
    """Generate and check candidates; raises ``PlanError`` for an unknown model or a blind home.

    ``hold``: held parts besides ``plan.hold``; ``noise``: the noise model to design for
    (default the data sheet's); ``motions(pivot, ref, n, rng) -> (n, 4, 4)``: another candidate
    generator (benchmarks: the seed paper's tilts), default ``_motions``."""
    try:
        arm = UrArm(cell.robot.model)
    except ValueError as e:
        raise PlanError(f"robot.model: {e}") from None
    home = resolve_home(cell, arm, T_base_flange_home, q_home)
    X, ref = _nominal(cell)
    rays = sensor_rays(cell.sensor.kind, cell.sensor.points, cell.sensor.fov_deg)
    kind = cell.sensor.kind
    T_cs_home = frames.T_carrier_sensor_batch(cell.mount, home.T_base_flange.as_matrix()[None],
                                              X)
    pts_home, ok_home, sure_home = _hits(cell, rays, ref, T_cs_home)
    n_home = int(sure_home.sum())
    if n_home < MIN_POINTS[kind]:
        near, far = cell.sensor.range_m
        raise PlanError(
            f"home pose cannot see the reference: {n_home} of {len(rays)} rays hit the "
            f"{ref.kind} within the measuring range {near * 1000:.0f}-{far * 1000:.0f} mm "
            f"(depth along the sensor's z, from the stored calibrated frame or else "
            f"tool.initial, and the reference; {MIN_POINTS[kind]} needed)")
    pivot = pts_home[0][ok_home[0]].mean(axis=0)
    n = n_candidates or cell.plan.candidates
    rng = np.random.default_rng(cell.plan.seed if seed is None else seed)
    M = _motions(cell, pivot, ref, n, rng) if motions is None else motions(pivot, ref, n, rng)
    T_cs = T_cs_home[0] @ M
    T_bf = frames.T_base_flange_batch(cell.mount, T_cs, X)

    q, reachable, within = arm.ik_nearest_batch(T_bf, home.q)
    manip = np.where(within, arm.manipulability_batch(q), 0.0)
    in_box = _in_box(cell, T_bf[:, :3, 3])
    pts, ok, sure = _hits(cell, rays, ref, T_cs)
    seen = sure.sum(axis=1) >= MIN_POINTS[kind]
    passes = [reachable, within, manip >= cell.limits.min_singularity, in_box, seen]
    alive = np.ones(n, dtype=bool)
    rejected: dict[str, int] = {}
    for name, good in zip(CHECKS, passes):
        failed = alive & ~good
        rejected[name] = int(failed.sum())
        alive &= good
    idx = np.flatnonzero(alive)
    problem = problem_for(cell, hold)
    pts_k = np.where(ok[idx, :, None], pts[idx], 0.0)
    info = per_pose_information(problem, State(X, ref), cell.mount, T_bf[idx], pts_k,
                                ok[idx], noise or noise_model(cell))
    return CandidatePool(T_bf[idx], q[idx], info, ok[idx].sum(axis=1), problem, rejected, n,
                         home)


# prediction and selection -------------------------------------------------------------------

def _targets(cell: CellConfig) -> np.ndarray:
    return np.array([cell.plan.target_std_mm / 1000.0] * 3
                    + [np.radians(cell.plan.target_std_deg)] * 3)


def targets_with_margin(cell: CellConfig, margin: Optional[float] = None) -> np.ndarray:
    """(6,) one-sigma the plan promises: the targets times ``1 - margin`` (m, rad)."""
    m = cell.plan.margin if margin is None else float(margin)
    if not 0.0 <= m < 1.0:
        raise PlanError(f"plan.margin {m}: a share in [0, 1)")
    return _targets(cell) * (1.0 - m)


def _score(M: np.ndarray, criterion: str, back: np.ndarray) -> np.ndarray:
    """Higher is better, for (K, r, r) candidate totals; ``back`` maps reduced parameters to
    the target-scaled sensor components."""
    if criterion == "D":
        return np.linalg.slogdet(M)[1]
    C = np.linalg.inv(M)
    Cs = np.einsum("si,kij,tj->kst", back, C, back)
    if criterion == "Ds":
        return -np.linalg.slogdet(Cs)[1]
    if criterion == "A":
        return -np.einsum("kss->k", Cs)
    return -np.linalg.eigvalsh(Cs)[:, -1]


def select_greedy(pool: CandidatePool, targets: np.ndarray, max_poses: int,
                  criterion: str = "D", min_poses: int = 1,
                  stop_at_target: bool = True, refine: bool = False,
                  time_budget_s: float = 4.0) -> tuple[list[int], Observability, bool]:
    """Optimal design over the pool: ``(chosen indices, prediction, target met)``.

    ``targets`` (6,): one-sigma goals, m then rad, for the sensor pose components (pass them
    with the margin applied). Plain greedy by ``criterion``; with ``refine`` (and
    ``stop_at_target``) the fewest poses that meet the targets (``design.select_fewest``).
    """
    if criterion not in CRITERIA:
        raise ValueError(f"criterion is one of {', '.join(CRITERIA)}, got {criterion!r}")
    if refine and stop_at_target:
        sel = design.select_fewest(pool.information, pool.problem, targets, max_poses,
                                   min_poses, time_budget_s)
        return sel.chosen, sel.obs, sel.met
    red = design.Reduced(pool.information, pool.problem, targets)
    K = len(red.Hr)
    A = red.A0.copy()
    chosen: list[int] = []
    available = np.ones(K, dtype=bool)
    met, obs = False, red.obs_all
    while len(chosen) < min(max_poses, K):
        score = _score(A[None] + red.Hr, criterion, red.back)
        best = int(np.argmax(np.where(available, score, -np.inf)))
        chosen.append(best)
        available[best] = False
        A = A + red.Hr[best]
        obs = red.observe(chosen)
        met = design.meets(obs, red.judged, red.targets)
        if stop_at_target and met and len(chosen) >= min_poses:
            break
    return chosen, obs, met


def plan(cell: CellConfig, *, T_base_flange_home: Optional[Pose] = None, q_home=None,
         n_candidates: Optional[int] = None, max_poses: Optional[int] = None,
         criterion: str = "D", min_poses: int = 6, seed: Optional[int] = None,
         refine: bool = True, margin: Optional[float] = None, hold=None,
         robot_error: Optional[RobotError] = None,
         time_budget_s: Optional[float] = None, detect: bool = False) -> Plan:
    """A checked, optimally designed plan for ``cell`` (see the module doc).

    ``margin`` overrides ``plan.margin``; ``hold`` adds held parts (a dataset's) to
    ``plan.hold``; ``robot_error``: an empirical robot error to design for instead of the data
    sheet's (``cellcal.plan_noise``). ``target_met``: every judged component within the target
    shrunk by the margin. With ``detect`` a verify plan chosen to detect a shift
    (``cellcal.verify_power.verify_plan``: exactly ``max_poses`` if given, else at least
    ``min_poses`` when given (else ``tolerances.verify_poses``) and as many more as detecting
    the tolerances' shift needs; ``target_met``: it detects it). Raises ``PlanError`` (unknown robot
    model, a home that cannot see the reference, too few candidates passing the checks: the
    counts per check are in the message).
    """
    if detect:
        from cellcal.verify_power import verify_plan  # noqa: PLC0415 (it builds on this module)
        return verify_plan(cell, n_poses=max_poses, n_min=min_poses if min_poses != 6 else None,
                           T_base_flange_home=T_base_flange_home,
                           q_home=q_home, seed=seed, n_candidates=n_candidates)[0]
    dn = design_noise(cell, robot_error)
    pool = build_pool(cell, n_candidates=n_candidates, T_base_flange_home=T_base_flange_home,
                      q_home=q_home, seed=seed, hold=hold, noise=dn.noise)
    n_max = max_poses or cell.plan.poses
    accepted = len(pool.q)
    need = min(min_poses, n_max)
    check_pool(cell, pool, need)
    budget = cell.plan.time_budget_s if time_budget_s is None else time_budget_s
    chosen, obs, met = select_greedy(pool, targets_with_margin(cell, margin), n_max, criterion,
                                     min_poses=need, refine=refine and criterion == "D",
                                     time_budget_s=budget)
    lim = cell.limits
    order = tour.order_poses(pool.home.q, pool.q[chosen], lim.joint_speed_rad_s,
                             lim.joint_accel_rad_s2)
    poses = [PlannedPose(i, Pose.from_matrix(pool.T_base_flange[chosen[k]]),
                         pool.q[chosen[k]].copy()) for i, k in enumerate(order)]
    return Plan(poses, list(obs.std_position), list(obs.std_orientation),
                list(obs.unobservable), pool.rejected, pool.generated, accepted, criterion,
                met, pool.home, obs, hold=hold_for(cell, hold))


def _in_box(cell: CellConfig, pos: np.ndarray) -> np.ndarray:
    """(k,) whether each flange position ``pos (k, 3)`` (m, base frame) is in
    ``limits.workspace``."""
    box = cell.limits.workspace
    return np.all((pos >= np.array(box.min)) & (pos <= np.array(box.max)), axis=1)


def check_pool(cell: CellConfig, pool, need: int) -> None:
    """A ``PlanError`` when fewer than ``need`` of ``pool``'s candidates passed the checks:
    the counts per check, and a home outside ``limits.workspace`` named."""
    if len(pool.q) >= need:
        return
    why = ", ".join(f"{k.replace('_', ' ')}: {v}" for k, v in pool.rejected.items() if v)
    box = cell.limits.workspace
    t = pool.home.T_base_flange.t
    home = ""
    if not _in_box(cell, t[None])[0]:
        home = (f"; the home pose itself is outside limits.workspace (the flange at "
                f"[{t[0]:.3f}, {t[1]:.3f}, {t[2]:.3f}] m, the box {list(box.min)} to "
                f"{list(box.max)})")
    raise PlanError(f"too few reachable poses: {len(pool.q)} of {pool.generated} candidates "
                    f"passed the checks, {need} needed (rejected - {why or 'none'}){home}; "
                    "widen limits.workspace or reduce plan.tilt_deg / roll_deg / standoff_m")


def plan_time(cell: CellConfig, p: Plan) -> tour.PlanTime:
    """The time the run of plan ``p`` takes at the cell's speeds (``cellcal.tour``)."""
    q = np.array([pp.q for pp in p.poses]) if p.poses else np.zeros((0, 6))
    return tour.plan_time(p.home.q, q, cell.limits.joint_speed_rad_s,
                          cell.limits.joint_accel_rad_s2, cell.robot.settle_packets,
                          cell.sensor.averaging)
