"""Analytic Jacobians against central finite differences, for every mount and reference."""

import numpy as np
import pytest

from cellcal.dataset import Sample
from cellcal.geometry import Pose
from cellcal.model import Batch, Problem, State, evaluate, retract
from cellcal.references import Plane, Sphere

rng = np.random.default_rng(3)


def make(mount, ref):
    samples = [Sample(Pose.from_ur(np.r_[rng.uniform(-0.5, 0.5, 3), rng.uniform(-2, 2, 3)]),
                      rng.uniform(-0.05, 0.05, (4, 3)) + [0, 0, 0.2]) for _ in range(5)]
    problem = Problem(mount, "cloud", ref.kind, isinstance(ref, Sphere) and not ref.radius_known)
    state = State(Pose.from_ur([0.05, -0.02, 0.1, 0.2, -0.3, 0.5]), ref)
    return problem, Batch.from_samples(mount, samples), state, samples


CASES = [("flange", Plane([0.1, -0.2, 1.0], 0.05)), ("cell", Plane([0.3, 0.1, -1.0], -0.1)),
         ("flange", Sphere([0.1, 0.2, -0.1], 0.05, False)), ("cell", Sphere([0, 0, 0.1], 0.03))]


@pytest.mark.parametrize("mount,ref", CASES)
def test_parameter_jacobian(mount, ref):
    problem, batch, state, _ = make(mount, ref)
    r0, J, _ = evaluate(problem, batch, state)
    h = 1e-7
    for k in range(len(problem.all_names)):
        d = np.zeros(len(problem.all_names))
        d[k] = h
        rp = evaluate(problem, batch, retract(problem, state, d))[0]
        rm = evaluate(problem, batch, retract(problem, state, -d))[0]
        fd = (rp - rm) / (2 * h)
        assert np.allclose(J[..., k], fd, atol=1e-6), problem.all_names[k]


@pytest.mark.parametrize("mount,ref", CASES)
def test_noise_jacobian(mount, ref):
    """G is the derivative by a right perturbation of the reported flange pose."""
    problem, _, state, samples = make(mount, ref)
    batch = Batch.from_samples(mount, samples)
    _, _, G = evaluate(problem, batch, state)
    h = 1e-7
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        def shifted(sign):
            s2 = [Sample(s.flange @ Pose.exp(sign * d), s.points) for s in samples]
            return evaluate(problem, Batch.from_samples(mount, s2), state)[0]
        fd = (shifted(1) - shifted(-1)) / (2 * h)
        assert np.allclose(G[..., k], fd, atol=1e-6)


def test_held_parameters_are_left_out():
    p = Problem("flange", "stripe", "plane", hold=frozenset({"orientation", "reference"}))
    assert list(p.free) == [0, 1, 2]
    p = Problem("flange", "point", "sphere", radius_free=True)
    assert p.n_params == 10


@pytest.mark.parametrize("mount", ["flange", "cell"])
def test_affine_linearization_equals_dense_for_planes(mount):
    from cellcal.linearization import AffineLinearization, DenseLinearization
    from cellcal.noise import NoiseModel
    problem, batch, state, _ = make(mount, Plane([0.1, -0.2, 1.0], 0.05))
    batch.mask[1, 2] = False                      # a padded point must count for nothing
    dense = DenseLinearization(problem, batch, state)
    affine = AffineLinearization(problem, batch, state)
    noise = NoiseModel(1e-5, 3e-5, 2e-5)
    dinv = rng.uniform(0.5, 2.0, batch.mask.shape) * batch.mask
    assert np.allclose(affine.r, dense.r, atol=1e-12)
    Zd, Za = dense.grams(dinv), affine.grams(dinv)
    assert np.allclose(Za, Zd, rtol=1e-9, atol=1e-12)
    vd, va = dense.variance(noise), affine.variance(noise)
    assert np.allclose(va[batch.mask], vd[batch.mask], rtol=1e-9)
