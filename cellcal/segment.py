"""Per-pose segmentation: find in each pose's points the cross-section the sensor must see.

Before the joint solve, every pose's points (sensor frame, m) are fitted on their own with the
shape a sensor of that kind sees on the reference, robustly (RANSAC over minimal samples, then a
least-squares refit and a threshold from the inliers' own spread):

* ``stripe`` on a plane: a line in the sensor's x-z plane;
* ``stripe`` on a sphere: a circle arc in the x-z plane, radius at most the sphere's;
* ``cloud`` on a plane: a plane; ``cloud`` on a sphere: a sphere patch (radius as known);
  a radius to be fitted within ``UNKNOWN_RADIUS_FACTOR`` of the header's (a flat background is
  an infinite circle or sphere otherwise, and holds more points);
* ``point``: one point per pose, nothing to segment.

Clutter, background surfaces, speckle and edge spikes fall outside. A pose where the shape is
not found (too few points agree: 10 % of a stripe's points, 5 % of a camera's) is reported by id
and left out of the joint fit. Works with up to 80 % clutter per pose for a stripe, 92 % for a
camera (a sphere of known radius is sampled through three points, every other batch of samples
a point and its nearest neighbours). The stripe circle gives the
sphere centre in the sensor frame up to the side of the laser plane (``centre_sensor``), which
the solver uses for closed-form starts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cellcal.stats import median

N_HYPOTHESES = 3000         # minimal samples per pose at most (99 % success at 11.5 % inliers
                            # for 3-point samples; as many as the best share found needs)
SCORE_POINTS = 400          # points used to score hypotheses (all are classified at the end)
FLOOR_M = 2e-5              # inlier threshold never below 20 um
UNKNOWN_RADIUS_FACTOR = 2.0  # a radius to be fitted lies within this factor of the header's
FIRST_THRESHOLD_M = 5e-4    # the RANSAC pass's threshold (before the inliers' spread is known)
K_SIGMA = 5.0               # final threshold: this many robust sigma of the inliers
EMPTY_POSE = "no points"    # the reason given for a pose the sensor gave nothing in
MIN_SHARE = 0.10            # a shape with fewer than this share of the pose's points: not found
MIN_SHARE_SURFACE = 0.025   # ... for a camera's plane or sphere patch (a surface, not a curve:
                            # speckle and a background seldom fit one by chance); half the
                            # 5 % a camera's data must hold in all (at 5 % a sphere holding
                            # 4.7 % of a pose's 1,813 points was left out, and a set with 5.2 %
                            # on the sphere ended as mostly clutter; an outside audit)
MIN_SURFACE_POINTS = 30     # ... and at least this many of its points (or half of them)
MAX_THRESHOLD_FIRSTS = 4    # the refined inlier threshold: at most this many RANSAC thresholds


@dataclass
class PoseShape:
    """What segmentation found in one pose. ``inliers`` (n,) bool over the pose's points."""

    index: int                          # position in the dataset's samples
    id: object                          # the sample's id (or its index)
    shape: str                          # "line", "circle", "plane", "sphere", "none"
    found: bool
    inliers: np.ndarray
    sigma_m: float = float("nan")       # robust spread of the inliers about the shape
    params: dict = field(default_factory=dict)
    reason: str = ""
    distances: np.ndarray | None = None   # each point's distance from the shape (m)


SURFACES = ("plane", "sphere")   # a camera's shapes; a stripe's are curves


def min_share(shape: str) -> float:
    """The smallest share of a pose's points a found ``shape`` holds."""
    return MIN_SHARE_SURFACE if shape in SURFACES else MIN_SHARE


def needed_text(shape: str) -> str:
    """What a found ``shape`` holds of a pose's points at least, in words."""
    points = f" and {MIN_SURFACE_POINTS} points" if shape in SURFACES else ""
    return f"{min_share(shape):.1%} of them{points}"


def _expected_shape(sensor_kind: str, reference_kind: str) -> str:
    if sensor_kind == "point":
        return "none"
    if sensor_kind == "stripe":
        return "line" if reference_kind == "plane" else "circle"
    return "plane" if reference_kind == "plane" else "sphere"


def _circles(P: np.ndarray):
    """Circles through triples ``P (k, 3, 2)``: centres (k, 2), radii (k,) (nan if collinear)."""
    a, b, c = P[:, 0], P[:, 1], P[:, 2]
    d = 2 * (a[:, 0] * (b[:, 1] - c[:, 1]) + b[:, 0] * (c[:, 1] - a[:, 1])
             + c[:, 0] * (a[:, 1] - b[:, 1]))
    a2, b2, c2 = (a ** 2).sum(1), (b ** 2).sum(1), (c ** 2).sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (a2 * (b[:, 1] - c[:, 1]) + b2 * (c[:, 1] - a[:, 1]) + c2 * (a[:, 1] - b[:, 1])) / d
        uy = (a2 * (c[:, 0] - b[:, 0]) + b2 * (a[:, 0] - c[:, 0]) + c2 * (b[:, 0] - a[:, 0])) / d
    cen = np.stack([ux, uy], axis=1)
    return cen, np.linalg.norm(a - cen, axis=1)


def _spheres_through_three(P: np.ndarray, R: float) -> dict:
    """The spheres of radius ``R`` through point triples ``P (k, 3, 3)``: both centres of each,
    ``circumcentre +- sqrt(R^2 - rho^2) n`` (``rho`` the triangle's circumradius, ``n`` its
    normal), as hypotheses ``{"c" (2k, 3), "r" (2k,)}``; nan where ``rho > R`` or collinear."""
    a, b, c = P[:, 0], P[:, 1], P[:, 2]
    u, v = b - a, c - a
    w = np.cross(u, v)
    w2 = (w * w).sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        # circumcentre: a + ((|u|^2 v - |v|^2 u) x w) / (2 |w|^2)
        cc = a + np.cross((u * u).sum(1)[:, None] * v - (v * v).sum(1)[:, None] * u, w) / \
            (2 * w2[:, None])
        rho2 = ((cc - a) ** 2).sum(1)
        h = np.sqrt(np.where(rho2 <= R * R, R * R - rho2, np.nan))
        n = w / np.sqrt(w2)[:, None]
    centres = np.concatenate([cc + h[:, None] * n, cc - h[:, None] * n])
    return {"c": centres, "r": np.full(len(centres), R)}


def _lsq(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least squares ``A x = b`` for a tall, narrow ``A`` by its normal equations (a few
    columns: far cheaper than an SVD of all rows); ``lstsq`` when they are singular."""
    try:
        return np.linalg.solve(A.T @ A, A.T @ b)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(A, b, rcond=None)[0]


def _round_lsq(q: np.ndarray, radius: float | None = None, c0: np.ndarray | None = None,
               steps: int = 5):
    """A circle (``q`` (n, 2)) or sphere (n, 3) by Gauss-Newton on geometric distances from
    ``c0``, else from the algebraic (Kasa) fit; ``radius`` given: only the centre is fitted.
    Returns (centre, radius)."""
    dim = q.shape[1]
    if c0 is None:
        sol = _lsq(np.hstack([2 * q, np.ones((len(q), 1))]), (q ** 2).sum(1))
        c = sol[:dim]
        r = float(np.sqrt(max(sol[dim] + c @ c, 1e-18)))
    else:
        c, r = c0, radius
    if radius is not None:
        r = radius
    for _ in range(steps):
        d = q - c
        dist = np.linalg.norm(d, axis=1)
        u = d / np.maximum(dist, 1e-15)[:, None]
        if radius is None:
            step = _lsq(np.hstack([-u, -np.ones((len(q), 1))]), -(dist - r))
            c, r = c + step[:dim], r + step[dim]
        else:
            c = c + _lsq(-u, -(dist - r))
    return c, abs(float(r))


def _circle_lsq(q: np.ndarray, max_radius: float | None = None):
    """The circle of ``_round_lsq``; a radius above ``max_radius`` is fixed there and the
    centre re-fitted."""
    c, r = _round_lsq(q)
    if max_radius is not None and r > max_radius:
        c, r = _round_lsq(q, max_radius, c0=c, steps=6)
    return c, r


def _plane_lsq(p: np.ndarray):
    c = p.mean(axis=0)
    _, _, Vt = np.linalg.svd(p - c, full_matrices=False)
    return c, Vt[-1]


class _Model:
    """One shape kind: minimal-sample hypotheses, distances, least-squares refit, validity."""

    def __init__(self, shape: str, radius: float | None, radius_known: bool):
        self.shape, self.R, self.known = shape, radius, radius_known
        # a sphere of known radius through three points (two of them): far more all-inlier
        # samples in heavy clutter than four points give (0.22^3 against 0.22^4)
        self.k = {"line": 2, "circle": 3, "plane": 3,
                  "sphere": 3 if (radius_known and radius) else 4}[shape]
        self.min_share = min_share(shape)
        # a surface also holds ``MIN_SURFACE_POINTS`` (or half the pose's points): speckle
        # alone gave a best sphere of up to 14 of 600 points (2.3 %)
        self.min_points = MIN_SURFACE_POINTS if shape in SURFACES else 0

    def needed(self, n: int) -> float:
        """The inliers a found shape holds among a pose's ``n`` points, at least."""
        return max(self.min_share * n, min(self.min_points, n / 2), self.k + 3)

    @property
    def max_radius(self) -> float | None:
        """The largest radius a hypothesis may have: the known one, or a radius to be fitted
        within ``UNKNOWN_RADIUS_FACTOR`` of the header's (None without one)."""
        if not self.R:
            return None
        return self.R if self.known else self.R * UNKNOWN_RADIUS_FACTOR

    def coords(self, p: np.ndarray) -> np.ndarray:
        return p[:, [0, 2]] if self.shape in ("line", "circle") else p

    def hypotheses(self, q: np.ndarray, idx: np.ndarray):
        S = q[idx]                                                   # (h, k, dim)
        if self.shape == "line":
            d = S[:, 1] - S[:, 0]
            n = np.stack([-d[:, 1], d[:, 0]], axis=1)
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
            return {"n": n, "o": (n * S[:, 0]).sum(1)}
        if self.shape == "plane":
            n = np.cross(S[:, 1] - S[:, 0], S[:, 2] - S[:, 0])
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
            return {"n": n, "o": (n * S[:, 0]).sum(1)}
        if self.shape == "circle":
            c, r = _circles(S)
            return {"c": c, "r": r}
        if self.k == 3:
            return _spheres_through_three(S, self.R)
        # sphere through 4 points: linear solve of |p|^2 = 2 c.p + e
        A = np.concatenate([2 * S, np.ones(S.shape[:2] + (1,))], axis=2)
        b = (S ** 2).sum(2)
        ok = np.abs(np.linalg.det(A)) > 1e-30
        sol = np.full((len(S), 4), np.nan)
        sol[ok] = np.linalg.solve(A[ok], b[ok][..., None])[..., 0]
        c = sol[:, :3]
        r = np.sqrt(np.maximum(sol[:, 3] + (c ** 2).sum(1), 0.0))
        return {"c": c, "r": r}

    def distances(self, h: dict, q: np.ndarray) -> np.ndarray:
        """(h, n) absolute distances of points ``q`` from every hypothesis."""
        if "n" in h:
            return np.abs(h["n"] @ q.T - h["o"][:, None])
        diff = q[None, :, :] - h["c"][:, None, :]
        r = h["r"] if (self.shape == "circle" or not self.known) else np.full(len(h["r"]), self.R)
        return np.abs(np.sqrt((diff ** 2).sum(2)) - r[:, None])

    def valid(self, h: dict, q: np.ndarray) -> np.ndarray:
        """Physically possible hypotheses: a circle no larger than the sphere; a sphere of
        about the known radius."""
        if "n" in h:
            return np.isfinite(h["o"]) & (np.linalg.norm(h["n"], axis=1) > 0.5)
        ok = np.isfinite(h["r"])
        if self.R is not None and self.known:
            if self.shape == "circle":
                ok &= (h["r"] <= self.R * 1.05 + FIRST_THRESHOLD_M) & (h["r"] >= 0.05 * self.R)
            else:
                ok &= np.abs(h["r"] - self.R) <= 0.2 * self.R + FIRST_THRESHOLD_M
        elif self.R:
            # a radius to be fitted is still about the header's: a background surface is a
            # huge sphere (a flat one a line, an infinite circle) that would hold more points
            ok &= h["r"] <= self.max_radius * 1.05 + FIRST_THRESHOLD_M
            if self.shape == "sphere":
                ok &= h["r"] >= self.R / UNKNOWN_RADIUS_FACTOR
        ok &= np.linalg.norm(h["c"], axis=1) > 0
        return ok

    def refit(self, q: np.ndarray):
        if self.shape in ("line", "plane"):
            c, n = _plane_lsq(q)
            return {"n": n[None], "o": np.array([n @ c])}
        if self.shape == "circle":
            c, r = _circle_lsq(q, self.max_radius)
            return {"c": c[None], "r": np.array([r])}
        c, r = _round_lsq(q, self.R if self.known else None)
        return {"c": c[None], "r": np.array([r])}

    def behind(self, h: dict, q: np.ndarray) -> bool:
        """Kept for the conventions' sake: real profilers place their origin anywhere, so the
        side of the arc the sensor sees is not checked (the radius bound is)."""
        return True


CHUNK = 100                 # hypotheses drawn at a time, until enough for the share found
NEIGHBOURS = 12             # a local sample's other points: among the first's this many nearest
                            # (a small sphere patch in a camera's wide view: 5-10 % of the
                            # points, 0.07^3 of uniform samples clean, most local ones)


def _needed(share: float, k: int, confidence: float = 0.99) -> int:
    """Minimal samples for ``confidence`` that one was all inliers at inlier ``share``."""
    p = share ** k
    if p <= 0:
        return N_HYPOTHESES
    if p >= 1:
        return CHUNK
    return int(np.ceil(np.log(1 - confidence) / np.log(1 - p)))


class _LazyRng:
    """``np.random.default_rng(seed)``, made on first use: a clean dataset never imports
    ``numpy.random`` (about 40 ms at start-up)."""

    def __init__(self, seed: int):
        self.seed, self._rng = seed, None

    def __getattr__(self, name):
        if self._rng is None:
            self._rng = np.random.default_rng(self.seed)
        return getattr(self._rng, name)


def _neighbours(q: np.ndarray, k: int) -> np.ndarray:
    """(n, k) indices of each point's ``k`` nearest others in ``q`` (n, d)."""
    k = min(k, len(q) - 1)
    sq = np.einsum("ij,ij->i", q, q)
    D = sq[:, None] - 2.0 * q @ q.T + sq
    np.fill_diagonal(D, np.inf)
    return np.argpartition(D, k - 1, axis=1)[:, :k]


def _fit_pose(model: _Model, p: np.ndarray, rng, floor_m: float):
    """(inliers bool (n,), sigma, params) or None when no shape is found."""
    q = model.coords(p)
    n = len(q)
    score_idx = np.arange(n) if n <= SCORE_POINTS else \
        np.sort(rng.choice(n, SCORE_POINTS, replace=False))
    qs = q[score_idx]
    first = max(FIRST_THRESHOLD_M, 5 * floor_m)
    # a clean pose needs no search: the least-squares shape already explains nearly all
    h0 = model.refit(q)
    d0 = model.distances(h0, q)[0]
    s0 = 1.4826 * float(median(d0))
    thr0 = max(K_SIGMA * s0, floor_m)
    if thr0 <= first and model.valid(h0, q)[0] and np.mean(d0 <= thr0) > 0.995:
        return d0 <= thr0, s0, _params(h0), d0
    if len(qs) < model.k:
        return None
    best, best_cost, tried = None, np.inf, 0
    near = None
    while tried < min(N_HYPOTHESES, _needed(best_share if best else 0.0, model.k)):
        if tried % (2 * CHUNK) == 0:
            idx = rng.integers(0, len(qs), (CHUNK, model.k))
        else:                   # every other chunk: a point and its neighbours (NAPSAC)
            near = _neighbours(qs, NEIGHBOURS) if near is None else near
            first_idx = rng.integers(0, len(qs), CHUNK)
            others = near[first_idx[:, None], rng.integers(0, near.shape[1],
                                                           (CHUNK, model.k - 1))]
            idx = np.concatenate([first_idx[:, None], others], axis=1)
        tried += CHUNK
        srt = np.sort(idx, axis=1)
        idx = idx[(np.diff(srt, axis=1) > 0).all(axis=1)]          # distinct points only
        h = model.hypotheses(qs, idx)
        ok = model.valid(h, qs)
        if not ok.any():
            continue
        h = {k: v[ok] for k, v in h.items()}
        D = model.distances(h, qs)
        # MSAC: truncated quadratic cost, not a bare count (prefers the tighter fit)
        cost = (np.minimum(D, first) ** 2).sum(1)
        k = int(np.argmin(cost))
        if cost[k] < best_cost:
            best_cost, best = cost[k], {kk: v[k:k + 1] for kk, v in h.items()}
            best_share = float(np.mean(D[k] <= first))
    if best is None:
        return None
    # refine: least squares on the inliers, threshold from their own spread, twice
    d = model.distances(best, q)[0]
    inl = d <= first
    if inl.any():               # the hypothesis' own spread first: arc ends have leverage
        inl = d <= max(K_SIGMA * 1.4826 * float(median(d[inl])), floor_m)
    sigma = float("nan")
    for _ in range(8):
        if inl.sum() < model.k + 2:
            return None
        best = model.refit(q[inl])
        d = model.distances(best, q)[0]
        sigma = 1.4826 * float(median(d[inl]))
        # at most a few RANSAC thresholds: a refit that took in clutter would otherwise widen
        # its threshold round after round until every point of the pose is an "inlier"
        thr = min(max(K_SIGMA * sigma, floor_m), MAX_THRESHOLD_FIRSTS * first)
        new = d <= thr
        if np.array_equal(new, inl):
            break
        inl = new
    if not model.behind(best, q[inl]) or not model.valid(best, q[inl])[0]:
        return None
    return inl, sigma, _params(best), model.distances(best, q)[0]


def _clean_flat(model: _Model, P: np.ndarray, floor_m: float):
    """The clean-pose test of ``_fit_pose`` for lines and planes, batched over poses with the
    same number of points ``P (k, n, 3)``: (clean (k,) bool, distances (k, n), sigma (k,),
    inlier thresholds (k,), normals (k, dim), offsets (k,)). A pose not clean goes through
    the search one by one."""
    q = np.ascontiguousarray(P[:, :, [0, 2]]) if model.shape == "line" else P
    m = q.shape[1]
    c = np.matmul(np.full(m, 1.0 / m), q)                      # (k, dim) means
    # the scatter about the mean without a centred copy (points within a metre, spread of mm:
    # double precision keeps it to 1e-10 of the spread)
    S = np.matmul(q.transpose(0, 2, 1), q) - m * c[:, :, None] * c[:, None, :]
    _, V = np.linalg.eigh(S)
    n = np.ascontiguousarray(V[:, :, 0])                # the direction of least spread
    d = np.matmul(q, n[:, :, None])[:, :, 0]
    d -= np.einsum("ki,ki->k", n, c)[:, None]
    np.abs(d, out=d)
    s0 = 1.4826 * median(d, axis=1)
    thr = np.maximum(K_SIGMA * s0, floor_m)
    first = max(FIRST_THRESHOLD_M, 5 * floor_m)
    clean = (thr <= first) & ((d <= thr[:, None]).mean(axis=1) > 0.995) & \
        np.all(np.isfinite(n), axis=1)
    return clean, d, s0, thr, n, np.einsum("ki,ki->k", n, c)


def _clean_poses(model: _Model | None, points: list[np.ndarray], floor_m: float) -> dict:
    """{pose index: (inliers, sigma, params, distances)} of the poses the batched clean test
    accepts (lines and planes only)."""
    out: dict = {}
    if model is None or model.shape not in ("line", "plane"):
        return out
    by_count: dict[int, list[int]] = {}
    for i, p in enumerate(points):
        if len(p) >= 2 * model.k + 4:
            by_count.setdefault(len(p), []).append(i)
    for idx in by_count.values():
        clean, d, s0, thr, n, o = _clean_flat(model, np.stack([points[i] for i in idx]),
                                               floor_m)
        for k in np.flatnonzero(clean):
            out[idx[k]] = (d[k] <= thr[k], float(s0[k]),
                           {"n": n[k].tolist(), "o": float(o[k])}, d[k])
    return out


def _params(h: dict) -> dict:
    return {k: v[0].tolist() if np.ndim(v[0]) else float(v[0]) for k, v in h.items()}


def segment(samples, sensor_kind: str, reference, noise_floor_m: float | None = None,
            seed: int = 0) -> list[PoseShape]:
    """Segment every sample's points (sensor frame). ``reference``: the header's reference
    (its kind and, for a sphere, its radius). ``noise_floor_m``: the smallest inlier threshold
    (the header's sensor noise when given)."""
    shape = _expected_shape(sensor_kind, reference.kind)
    radius = getattr(reference, "radius", None)
    known = bool(getattr(reference, "radius_known", True))
    if radius is not None and radius <= 0:
        shape = "none"                         # a fixed point: nothing to segment per pose
    model = None if shape == "none" else _Model(shape, radius, known)
    floor = max(FLOOR_M, 4 * (noise_floor_m or 0.0))
    out = []
    points = [np.asarray(s.points, dtype=float).reshape(-1, 3) for s in samples]
    clean = _clean_poses(model, points, floor)
    for i, s in enumerate(samples):
        p = points[i]
        sid = s.id if s.id is not None else i
        n = len(p)
        if model is None or n < 2 * model.k + 4:
            out.append(PoseShape(i, sid, shape, n > 0, np.ones(n, bool),
                                 reason="" if n else EMPTY_POSE))
            continue
        # each pose its own stream from the same seed: the draws do not depend on the poses
        # before it (with the file's lines shuffled, a cluttered sphere's result moved 0.36
        # of its one-sigma)
        fit = clean[i] if i in clean else _fit_pose(model, p, _LazyRng(seed), floor)
        if fit is None:
            out.append(PoseShape(i, sid, shape, False, np.zeros(n, bool),
                                 reason=f"no {shape} found in its {n} points"))
            continue
        inl, sigma, params, dist = fit
        if inl.sum() < model.needed(n):
            out.append(PoseShape(i, sid, shape, False, np.zeros(n, bool), sigma, params,
                                 reason=f"the best {shape} holds only {int(inl.sum())} of its "
                                        f"{n} points"))
            continue
        out.append(PoseShape(i, sid, shape, True, inl, sigma, params, distances=dist))
    # the sensor's noise is the same in every pose: a pose's own spread (few points) is not
    # allowed to cut below the pooled one
    sig = [o.sigma_m for o in out if o.found and o.distances is not None and
           np.isfinite(o.sigma_m)]
    if sig:
        pooled = float(median(sig))
        for o in out:
            if o.found and o.distances is not None:
                o.inliers = o.inliers | (o.distances <= max(K_SIGMA * pooled, floor))
    return out


def centre_sensor(shape: PoseShape, radius: float, side: float) -> np.ndarray | None:
    """The sphere centre in the sensor frame from a stripe's circle, on the laser plane's
    ``side`` (+1: +y, -1: -y); None when the pose has no circle."""
    if shape.shape != "circle" or not shape.found or "c" not in shape.params:
        return None
    cx, cz = shape.params["c"]
    rho = float(shape.params["r"])
    h = float(np.sqrt(max(radius ** 2 - rho ** 2, 0.0)))
    return np.array([cx, side * h, cz])
