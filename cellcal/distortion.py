"""Is the sensor's own model wrong? A score test for non-rigid distortions of its points.

A rigid error of the sensor (where it sits, how it is turned) is what the solve estimates. What
it cannot absorb is a distortion of the measured points themselves: a scale error along the
stripe or of the depth, a shear of the laser plane. Each candidate ``k`` moves a sensor-frame
point by ``delta_k * D_k(p)`` (``D``: ``x e_x`` for a scale along x, ``z e_x + x e_z`` for the
laser plane's shear, ...); its residual signature is ``s_k = (dr/dp_sensor) . D_k(p)``. At the
solution the distortion amplitudes are estimated jointly with the fitted parameters by one GLS
step under the per-pose noise model (``cellcal.gls``), so random per-pose flange errors, which
also tilt a stripe's residuals, are told apart from one distortion shared by every pose. Its
one-sigma is a leave-one-pose-out jackknife's (the model's when there is none): a real arm's
systematic errors, which no noise model holds, spread it, and a noise model estimated with the
distortion left out has already grown to absorb it. A distortion is reported when its
amplitude is more than ``Z_LIMIT`` of its own one-sigma and either freeing it would move the
sensor pose by more than ``SHIFT_LIMIT`` of the result's (larger) one-sigma in some component,
or it takes away more than ``SHARE_LIMIT`` of the residuals' rms: a distortion that matters for
the answer. They are taken one at a time, the most significant first, each next one judged with
those taken freed too; one more significant that would not matter is freed, not reported.
The signatures are taken at each point's foot on the fitted surface (``_signatures``): at the
measured point they hold the residual itself, which with many points a pose reads as a
distortion that is not there. The amplitude is the correction: the sensor reads ``-amplitude``
too long (``x' = (1 - a) x``). Units: amplitudes dimensionless (m per m); effects and shifts m
and rad.
"""

from __future__ import annotations

import numpy as np

from cellcal import gls
from cellcal.empirical import jackknife_of_grams, pose_order
from cellcal.linearization import affine, affine_rows, moments, virtual_batch
from cellcal.model import Batch, Problem, State, evaluate, point_gradient_sensor
from cellcal.noise import NoiseModel

Z_LIMIT = 5.0              # the amplitude against its own one-sigma, and ...
SHIFT_LIMIT = 2.0          # ... what freeing it moves in the result, in the result's one-sigma,
SHARE_LIMIT = 0.3          # ... or the share of the residuals' rms it takes away (plain weights)
MAX_AMPLITUDE = 0.2        # a larger estimate is no sensor's error but a degenerate pose set
MAX_POINTS = 30000

# (name, [(coordinate moved, coordinate it is proportional to), ...]) per sensor kind
CANDIDATES = {
    "stripe": [("a scale error along the stripe (sensor x)", [(0, 0)]),
               ("a depth scale error (sensor z)", [(2, 2)]),
               ("a shear of the laser plane (x with z)", [(0, 2), (2, 0)])],
    "cloud": [("a scale error along sensor x", [(0, 0)]),
              ("a scale error along sensor y", [(1, 1)]),
              ("a depth scale error (sensor z)", [(2, 2)])],
    "point": [("a distance scale error (along the beam)", [(2, 2)])],
}


def _signatures(batch: Batch, grad_s: np.ndarray, r: np.ndarray,
                kind: str) -> tuple[list[str], np.ndarray]:
    """(names, ``S (n, m, k)``, m per unit amplitude): each candidate's signature taken at the
    point's foot on the fitted surface, ``p_sensor - r g / |g|^2`` (``g = grad_s``, sensor
    frame), not at the measured point. At the measured point a signature holds the residual
    itself (the three scales of a cloud add up to ``g . p = r - const``), so its score picks up
    ``r^T Sigma^-1 r``-like terms, of sensor noise and of the robot's per-pose error, that
    grow with the points per pose while what a shared distortion can be told from is bounded
    by the poses: 40 poses x 10,000 clean points read as a 0.2 % depth scale at 8 sigma. At
    the foot the signature no longer moves with the residual, and a real distortion's is the
    same to first order."""
    foot = r / np.maximum(np.einsum("...i,...i->...", grad_s, grad_s), 1e-300)
    names, cols = [], []
    for name, terms in CANDIDATES[kind]:
        s = sum(grad_s[..., moved] * (batch.p_s[..., by] - foot * grad_s[..., by])
                for moved, by in terms)
        names.append(name)
        cols.append(s)
    return names, np.stack(cols, axis=-1)


def sensor_distortions(problem: Problem, batch: Batch, state: State, noise: NoiseModel,
                       inliers: np.ndarray, std_pose: list,
                       held: np.ndarray | None = None) -> list[dict]:
    """[{"name", "amplitude", "std", "z", "effect_m", "shift", "shift_sigmas"}] of the
    distortions that matter. ``std_pose``: the result's one-sigma over x, y, z, rx, ry, rz
    (None where held or unobservable); ``shift``: the same six components moved by freeing the
    distortion (m, rad). ``held (P, h)``: directions over the freed parameters the result
    holds; they stay held here too (free, a depth scale and a weak translation along the beam
    trade off without bound)."""
    if problem.sensor_kind not in CANDIDATES or noise is None or not inliers.any():
        return []
    many = affine(problem, batch)          # a plane: every column affine in the point
    if not many:
        batch, inliers = batch.thin(max(MAX_POINTS // max(len(batch.A_R), 1), 10), inliers)
    names, C, P, k = _columns(problem, virtual_batch(batch) if many else batch, state)
    m = batch.mask & inliers
    d = gls.dinv(batch.mask, inliers.astype(float), noise)
    if many:
        W = affine_rows(C)
        Z = np.matmul(W.transpose(0, 2, 1), np.matmul(moments(batch, d), W))
        WS = W[:, :, 1 + P:1 + P + k]
        S_ss = np.einsum("nia,nij,nja->a", WS, moments(batch, m.astype(float)), WS)
    else:
        Z = np.matmul((C * d[..., None]).transpose(0, 2, 1), C)
        S_ss = (C[..., 1 + P:1 + P + k][m] ** 2).sum(axis=0)
    S_rms = np.sqrt(S_ss / max(int(m.sum()), 1))               # each signature's rms (m)
    B = np.eye(P)                          # the rigid parameters solved: all, or what is not held
    if held is not None and held.shape[1]:
        Q, _ = np.linalg.qr(np.hstack([held, np.eye(P)]))
        B = Q[:, held.shape[1]:P]
        T = np.eye(Z.shape[-1])
        T = np.delete(T, range(1 + B.shape[1], 1 + P), axis=1)
        T[1:1 + P, 1:1 + B.shape[1]] = B
        Z = T.T @ Z @ T
        P = B.shape[1]
    ne = gls.normal_equations(Z, P + k, noise)
    H, g = ne.H, ne.g
    counts = m.sum(axis=1).astype(float)
    # plain least squares (unit weights) on the same columns: how much of the misfit it explains
    S1 = Z.sum(axis=0) * max(noise.sensor_m, 1e-9) ** 2          # Z without 1 / sensor^2
    H1, g1, c0 = S1[1:, 1:], S1[1:, 0], float(S1[0, 0])
    rigid = list(range(P))
    pose_index = [int(np.flatnonzero(problem.free == j)[0]) if j in problem.free else None
                  for j in range(6)]
    # forward selection: the most significant distortion first, each next one judged with
    # those already taken freed too (correlated candidates do not all light up)
    order = pose_order(batch)          # the jackknife's pose groups, the same for every one
    taken: list[int] = []
    out = []
    while True:
        base = rigid + [P + t for t in taken]
        step0 = -np.linalg.pinv(H[np.ix_(base, base)], rcond=1e-12, hermitian=True) @ g[base]
        left = c0 - _gain(H1, g1, base)
        cands = []
        for i in range(k):
            if i in taken:
                continue
            sel = base + [P + i]
            cov = np.linalg.pinv(H[np.ix_(sel, sel)], rcond=1e-12, hermitian=True)
            # a distortion the fitted parameters imitate (a rigid turn of the stripe): no test
            if not H[P + i, P + i] > 0 or 1.0 / max(cov[-1, -1], 1e-300) < 1e-6 * H[P + i, P + i]:
                continue
            step = -cov @ g[sel]
            amp, std_model = float(step[-1]), float(np.sqrt(max(cov[-1, -1], 0.0)))
            moved = B @ (step[:P] - step0[:P])
            shift = [None if j is None else float(moved[j]) for j in pose_index]
            sig = max([abs(v) / s for v, s in zip(shift, std_pose)
                       if v is not None and s is not None and s > 0], default=0.0)
            explained = 1.0 - np.sqrt(max(c0 - _gain(H1, g1, sel), 0.0) / max(left, 1e-300))
            cands.append({"name": names[i], "amplitude": amp, "std_model": std_model,
                          "effect_m": abs(amp) * float(S_rms[i]), "shift": shift,
                          "shift_sigmas": sig, "rms_explained": explained, "_i": i,
                          "_matters": (sig > SHIFT_LIMIT or explained > SHARE_LIMIT)
                          and abs(amp) <= MAX_AMPLITUDE})

        def std_of(i: int) -> float:
            sel = base + [P + i]
            return _jackknife_std(Z, counts, P, k, taken + [i], noise, H[np.ix_(sel, sel)],
                                  order)

        best = _most_significant([c for c in cands if c["_matters"]], Z_LIMIT, std_of)
        if best is None:
            return out
        # one more significant that would not matter is freed first and not reported: else the
        # one imitating part of it is reported in its place (a real x scale as a depth scale)
        rival = _most_significant([c for c in cands if not c["_matters"]], best["z"], std_of)
        taken.append((rival or best)["_i"])
        if rival is None:
            out.append({key: v for key, v in best.items() if not key.startswith("_")})


def _most_significant(cands: list, above: float, std_of):
    """The candidate of ``cands`` whose amplitude is the most one-sigmas beyond ``above``, or
    None. Each one's one-sigma (``std``, and ``z``, set on it) is the larger of the
    jackknife's ``std_of(index)`` and the model's with the noise scaled to what the
    distortion leaves of the residuals (the jackknife's alone, 2.7 times below the model's
    with 15 poses, named a depth scale of -0.08 % at 8 sigma in clean data, an outside audit;
    a real distortion takes its share out of the noise it was estimated with); computed here
    only: the costly part."""
    best = None
    for c in cands:
        if "z" not in c:
            c["std_jackknife"] = std_of(c["_i"])
            c["std"] = max(c["std_jackknife"], c["std_model"] * (1.0 - c["rms_explained"]))
            c["z"] = abs(c["amplitude"]) / c["std"] if c["std"] > 0 else 0.0
        if c["z"] > above and (best is None or c["z"] > best["z"]):
            best = c
    return best


def _columns(problem: Problem, batch: Batch, state: State):
    """(names, ``C = [r | J | S | G]`` per point, P, k): the residuals, the Jacobian, the k
    distortions' signatures and the flange-error columns."""
    r, J, G = evaluate(problem, batch, state)
    names, S = _signatures(batch, point_gradient_sensor(batch, state), r, problem.sensor_kind)
    return names, np.concatenate([r[..., None], J, S, G], axis=-1), J.shape[-1], S.shape[-1]


def _jackknife_std(Z, counts, P: int, k: int, chosen: list, noise, H_sel,
                   order: np.ndarray) -> float:
    """The leave-one-pose-out one-sigma of the last of ``chosen`` distortions, estimated with
    the pose and the other chosen ones (``cellcal.empirical``; ``Z``: the per-pose grams of
    ``[r | J | S | G]``): real arms' systematic errors, which the noise model does not hold,
    spread it too. 0 when it cannot be computed."""
    cols = list(range(1 + P)) + [1 + P + c for c in chosen] + \
        list(range(1 + P + k, Z.shape[-1]))
    Ps = P + len(chosen)
    d = np.sqrt(np.maximum(np.diag(H_sel), 1e-300))
    w, U = np.linalg.eigh(H_sel / np.outer(d, d))
    keep = w > 1e-10 * max(w.max(), 1e-300)
    basis, _ = np.linalg.qr(U[:, keep] * d[:, None])
    jk = jackknife_of_grams(Z[:, cols][:, :, cols], counts, noise, Ps, basis, order)
    return float(jk.std_free[-1]) if jk is not None and np.isfinite(jk.std_free[-1]) else 0.0


def _gain(H: np.ndarray, g: np.ndarray, sel: list) -> float:
    """The drop of a least-squares cost when the columns ``sel`` are fitted."""
    Hs, gs = H[np.ix_(sel, sel)], g[sel]
    return float(gs @ np.linalg.pinv(Hs, rcond=1e-12, hermitian=True) @ gs)
