"""Synthetic datasets for the solver's tests and benchmarks (geometry only, no robot model).

The true sensor pose is placed so that the sensor looks at the reference from a standoff of
0.15-0.25 m with tilts up to ``tilt_deg``, rolls about its axis and points of the reference seen
across the field of view; the flange poses follow from it. Robot noise is a right perturbation of
the reported flange pose; sensor noise lies along each ray. Units m, rad.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from cellcal.dataset import Dataset, Header, Sample
from cellcal.geometry import Pose
from cellcal.noise import NoiseModel
from cellcal.references import Plane, Sphere

TRUE_T_FLANGE_SENSOR = Pose.from_ur([0.045, -0.02, 0.11, 0.15, -0.25, 0.6])


def _rays(kind: str, n_points: int, fov_deg: float = 30.0) -> np.ndarray:
    if kind == "point":
        return np.array([[0.0, 0.0, 1.0]])
    a = np.radians(np.linspace(-fov_deg / 2, fov_deg / 2, n_points))
    if kind == "stripe":
        return np.stack([np.sin(a), np.zeros_like(a), np.cos(a)], axis=1)
    k = int(round(np.sqrt(n_points)))
    g = np.radians(np.linspace(-fov_deg / 2, fov_deg / 2, k))
    gx, gy = np.meshgrid(np.tan(g), np.tan(g))
    d = np.stack([gx.ravel(), gy.ravel(), np.ones(gx.size)], axis=1)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _hit(ref, origin, dirs):
    """Ray parameters s >= 0 where origin + s d meets the reference (nan if none)."""
    if isinstance(ref, Plane):
        den = dirs @ ref.normal
        s = (ref.offset - origin @ ref.normal) / np.where(np.abs(den) < 1e-9, np.nan, den)
        return np.where(s > 0, s, np.nan)
    oc = origin - ref.center
    b = dirs @ oc
    c = oc @ oc - ref.radius ** 2
    disc = b ** 2 - c
    s = -b - np.sqrt(np.where(disc >= 0, disc, np.nan))
    return np.where(s > 0, s, np.nan)


def make_dataset(kind="stripe", reference="plane", mount="flange", n_poses=20, n_points=10,
                 tilt_deg=30.0, noise=NoiseModel(1e-5, 3e-5, 2e-5), seed=0,
                 initial_error=(0.010, 5.0), reference_error=(0.0001, 0.05), spike_rate=0.0,
                 truth: Pose = TRUE_T_FLANGE_SENSOR, radius_known=True, header_noise=True,
                 roll_deg=90.0, fixed_orientation=False, two_axis_tilts=False) -> Dataset:
    """A dataset and its truth (``header.truth``); ``initial_error`` = (m, deg) off the truth."""
    rng = np.random.default_rng(seed)
    if reference == "plane":
        ref_true = Plane(Rotation.from_rotvec([0.05, -0.03, 0]).apply([0, 0, 1.0]), 0.02)
    else:
        ref_true = Sphere([0.0, 0.0, 0.0], 0.05, radius_known)
    if mount == "flange":
        X_true = truth
    else:
        X_true = Pose.from_ur([0.6, -0.1, 0.45, np.pi, 0.1, 0.2])    # T_base_sensor
        ref_true = (Plane([0, 0, 1.0], 0.03) if reference == "plane"
                    else Sphere([0.0, 0.01, 0.06], 0.04, radius_known))
    dirs = _rays(kind, n_points)
    samples = []
    centre = np.array([0.5, 0.0, 0.0])
    for i in range(n_poses):
        standoff = rng.uniform(0.15, 0.25)
        tilt = np.radians(rng.uniform(0, tilt_deg)) * rng.choice([-1, 1])
        tilt_axis = rng.uniform(0, 2 * np.pi)
        roll = np.radians(rng.uniform(-roll_deg, roll_deg))
        if fixed_orientation:
            tilt, roll = 0.0, 0.0
        R_tilt = Rotation.from_rotvec(tilt * np.array([np.cos(tilt_axis), np.sin(tilt_axis), 0]))
        # look along -n of the surface at the aim point; roll about the view axis
        if isinstance(ref_true, Plane):
            n = ref_true.normal
            aim = centre * (mount == "flange") + rng.uniform(-0.03, 0.03, 3) * [1, 1, 0]
            aim = aim - (aim @ n - ref_true.offset) * n
        else:
            up = np.array([0, 0, 1.0]) if mount == "flange" else np.array([0, 0, -1.0])
            n = R_tilt.apply(up)
            aim = ref_true.center + ref_true.radius * n
        # view direction: against the surface normal, tilted by up to tilt_deg again
        # a view direction uniformly distributed in the cone of half-angle tilt_deg
        extra = np.arccos(rng.uniform(np.cos(np.radians(tilt_deg)), 1.0)) * (not fixed_orientation)
        e_axis = np.cross(n, rng.normal(size=3))
        e_axis /= np.linalg.norm(e_axis)
        z = -Rotation.from_rotvec(extra * e_axis).apply(n)
        if two_axis_tilts and not fixed_orientation:   # tilts about two axes, each up to tilt_deg
            a, b = np.radians(rng.uniform(-tilt_deg, tilt_deg, 2))
            z = -(Rotation.from_rotvec([a, 0, 0]) * Rotation.from_rotvec([0, b, 0])).apply(n)
        helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        R_view = np.stack([x, np.cross(z, x), z], axis=1) @ Rotation.from_rotvec(
            [0, 0, roll]).as_matrix()
        offset_in_fov = rng.uniform(-0.3, 0.3) * np.radians(15) * (not fixed_orientation)
        R_view = R_view @ Rotation.from_rotvec([0, offset_in_fov, 0]).as_matrix()
        origin = aim - standoff * (R_view @ [0, 0, 1.0])
        if mount == "flange":
            T_bs = Pose(R_view, origin)
            T_bf_true = T_bs @ X_true.inverse()
            ref_local, T_frame = ref_true, T_bs               # sensor origin/rays in base
        else:
            # reference rides on the flange; place the flange so the reference sits at the aim
            T_fs_view = Pose(R_view, origin)                   # sensor as seen from the flange
            T_bf_true = X_true @ T_fs_view.inverse()
            ref_local, T_frame = ref_true, T_fs_view
        d_world = dirs @ T_frame.R.T
        s = _hit(ref_local, T_frame.t, d_world)
        ok = np.isfinite(s)
        s = s + rng.normal(0, noise.sensor_m, s.shape)
        p_s = dirs * s[:, None]
        p_s = p_s[ok]
        if spike_rate > 0 and len(p_s):
            spike = rng.random(len(p_s)) < spike_rate
            p_s[spike, 2] += rng.uniform(0.002, 0.010, spike.sum()) * rng.choice([-1, 1], spike.sum())
        delta = np.concatenate([rng.normal(0, noise.robot_position_m, 3),
                                rng.normal(0, noise.robot_orientation_rad, 3)])
        T_bf_reported = T_bf_true @ Pose.exp(-delta)
        samples.append(Sample(T_bf_reported, p_s, id=i))
    err_m, err_deg = initial_error
    dirn = rng.normal(size=3)
    dirn /= np.linalg.norm(dirn)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    initial = Pose(X_true.R @ Rotation.from_rotvec(axis * np.radians(err_deg)).as_matrix(),
                   X_true.t + dirn * err_m)
    ref0 = _perturb_reference(ref_true, reference_error, rng)
    header = Header(mount, {"kind": kind, "name": "synthetic"}, ref0, initial,
                    noise=noise.to_dict() if header_noise else None,
                    truth={"sensor_pose": X_true.as_ur().tolist(), "reference": ref_true.to_dict()})
    return Dataset(header, samples, "<synthetic>")


def _perturb_reference(ref, error, rng):
    err_m, err_deg = error
    if isinstance(ref, Plane):
        axis = np.cross(ref.normal, rng.normal(size=3))
        axis /= np.linalg.norm(axis)
        n = Rotation.from_rotvec(axis * np.radians(err_deg)).apply(ref.normal)
        return Plane(n, ref.offset + err_m * rng.choice([-1, 1]))
    d = rng.normal(size=3)
    return Sphere(ref.center + d / np.linalg.norm(d) * err_m, ref.radius, ref.radius_known)


def pose_error(ds: Dataset, X: Pose) -> tuple[float, float, np.ndarray]:
    """(position error m, rotation error rad, 6-vector [dt parent axes, dw sensor axes])."""
    T = Pose.from_ur(ds.header.truth["sensor_pose"])
    dt = X.t - T.t
    dw = (Pose(T.R.T @ X.R, np.zeros(3))).log()[3:]
    return float(np.linalg.norm(dt)), float(np.linalg.norm(dw)), np.concatenate([dt, dw])


def add_clutter(ds: Dataset, share: float = 0.75, background: bool = True,
                empty_poses=(), seed: int = 0, fov_deg: float = 30.0) -> Dataset:
    """Scans made like real ones: per pose, points that are not on the reference, until they
    are ``share`` of the pose's points: the stripe's rays that miss a sphere hit a background
    plane behind it (``background``, base frame ``z = centre_z - 0.08 m``), and the rest is
    speckle spread over the field of view (depth 0.08-0.35 m). Poses in ``empty_poses`` (by
    index) hold speckle only. Flange mount, stripe sensors. Truth and header stay as they were."""
    rng = np.random.default_rng(seed)
    X = Pose.from_ur(ds.header.truth["sensor_pose"])
    ref = ds.header.reference
    z_bg = (ref.center[2] - 0.08) if isinstance(ref, Sphere) else None
    out = []
    for i, s in enumerate(ds.samples):
        pts = np.asarray(s.points, dtype=float).reshape(-1, 3)
        if i in empty_poses:
            pts = pts[:0]
        T_bs = s.flange @ X
        n_on = max(len(pts), 10)
        n_clutter = int(round(n_on * share / max(1 - share, 1e-3)))
        extra = []
        if background and z_bg is not None:
            a = np.radians(np.linspace(-fov_deg / 2, fov_deg / 2, 3 * n_on))
            d = np.stack([np.sin(a), np.zeros_like(a), np.cos(a)], axis=1)
            dw = d @ T_bs.R.T
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (z_bg - T_bs.t[2]) / dw[:, 2]
            hit_sphere = np.isfinite(_hit(Sphere(ref.center, ref.radius), T_bs.t, dw))
            ok = np.isfinite(t) & (t > 0) & ~hit_sphere
            bg = d[ok] * t[ok, None]
            bg = bg[: n_clutter // 2]
            extra.append(bg + rng.normal(0, 2e-5, bg.shape) * [1, 0, 1])
        n_sp = n_clutter - sum(len(e) for e in extra)
        if n_sp > 0:
            a = np.radians(rng.uniform(-fov_deg / 2, fov_deg / 2, n_sp))
            depth = rng.uniform(0.08, 0.35, n_sp)
            extra.append(np.stack([np.tan(a) * depth, np.zeros(n_sp), depth], axis=1))
        allp = np.vstack([pts] + extra) if extra else pts
        rng.shuffle(allp)
        out.append(Sample(s.flange, allp, id=s.id))
    return Dataset(ds.header, out, ds.path)


def add_background_cloud(ds: Dataset, n_rays: int = 900, speckle: float = 0.1,
                         fov_deg: float = 40.0, seed: int = 0) -> Dataset:
    """A 3D camera's scans of a sphere: a ray grid over ``fov_deg`` whose rays that miss the
    sphere hit a background plane 60 mm below its centre (base ``z``), within 0.5 m, with
    ``speckle`` times as many speckle points over the view (depth 0.08-0.4 m): about 75 %
    clutter at the defaults. The points of ``ds`` are replaced; 10 um noise along each ray."""
    rng = np.random.default_rng(seed)
    X = Pose.from_ur(ds.header.truth["sensor_pose"])
    ref = Sphere(np.array(ds.header.truth["reference"]["center"]),
                 ds.header.truth["reference"]["radius"])
    background = Plane(np.array([0.0, 0.0, 1.0]), ref.center[2] - 0.06)
    dirs = _rays("cloud", n_rays, fov_deg)
    tan = np.tan(np.radians(fov_deg / 2))
    out = []
    for s in ds.samples:
        T = s.flange @ X
        dw = dirs @ T.R.T
        t_sphere = _hit(ref, T.t, dw)
        t = np.where(np.isfinite(t_sphere), t_sphere, _hit(background, T.t, dw))
        ok = np.isfinite(t) & (t < 0.5)
        pts = dirs[ok] * (t[ok] + rng.normal(0, 1e-5, ok.sum()))[:, None]
        n_sp = int(speckle * len(pts))
        xy, depth = rng.uniform(-tan, tan, (n_sp, 2)), rng.uniform(0.08, 0.4, n_sp)
        allp = np.vstack([pts, np.column_stack([xy * depth[:, None], depth])])
        rng.shuffle(allp)
        out.append(Sample(s.flange, allp, id=s.id))
    return Dataset(ds.header, out, ds.path)


def add_pocket(ds: Dataset, depth_m: float = 0.004, width: float = 0.35, seed: int = 0) -> Dataset:
    """A plane with a pocket: the middle ``width`` share of each stripe sees a floor
    ``depth_m`` behind the plane (a second, parallel surface), points moved along their rays."""
    out = []
    for s in ds.samples:
        p = np.asarray(s.points, dtype=float).reshape(-1, 3).copy()
        if len(p) >= 5:
            order = np.argsort(p[:, 0])
            k0 = int(len(p) * (0.5 - width / 2))
            k1 = int(len(p) * (0.5 + width / 2))
            idx = order[k0:k1]
            p[idx] *= (1 + depth_m / np.linalg.norm(p[idx], axis=1))[:, None]
        out.append(Sample(s.flange, p, id=s.id))
    return Dataset(ds.header, out, ds.path)


def make_pivot(n_poses: int = 25, noise_m: float = 2e-5, seed: int = 0,
               point=(0.5, 0.1, 0.05), cone_deg: float = 35.0) -> Dataset:
    """A point sensor aimed at one fixed point from many orientations (a pivot): the
    reference is a sphere of radius 0 at ``point`` (base frame), the first guess 5 mm / 3 deg
    off. Robot noise none; sensor noise along the beam."""
    rng = np.random.default_rng(seed)
    X = TRUE_T_FLANGE_SENSOR
    c = np.asarray(point, dtype=float)
    samples = []
    for i in range(n_poses):
        ang = np.radians(rng.uniform(0, cone_deg))
        axis = np.array([np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a), 0.0])
        z = Rotation.from_rotvec(ang * axis).apply([0, 0, -1.0])
        helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z], axis=1) @ Rotation.from_rotvec(
            [0, 0, rng.uniform(-np.pi, np.pi)]).as_matrix()
        s = rng.uniform(0.1, 0.2)
        T_bs = Pose(R, c - s * z)
        p = np.array([[0.0, 0.0, s + rng.normal(0, noise_m)]])
        samples.append(Sample(T_bs @ X.inverse(), p, id=i))
    initial = Pose(X.R @ Rotation.from_rotvec(np.radians(3) * np.array([0.6, 0.8, 0])).as_matrix(),
                   X.t + [0.003, -0.004, 0.0])
    header = Header("flange", {"kind": "point", "name": "synthetic pivot"},
                    Sphere(c + [0.004, 0.0, -0.003], 0.0, True), initial,
                    truth={"sensor_pose": X.as_ur().tolist(),
                           "reference": Sphere(c, 0.0, True).to_dict()})
    return Dataset(header, samples, "<synthetic pivot>")
