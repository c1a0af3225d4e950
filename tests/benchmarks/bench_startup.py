"""Prints the start-up and whole-process figures (issue 9). Run:
``.venv/bin/python tests/benchmarks/bench_startup.py`` (from the repository root).

1. ``python -c "import numpy"``: the baseline, on this machine in this run.
2. ``cellcal --help``: target at most 1.5 x the baseline.
3. ``cellcal solve`` on a 20-pose file (``config/datasets/stripe-plane.jsonl``): at most 2.5 x.
4. ``cellcal solve`` as a whole process (start, read, solve, print) on 500 poses x 400 points
   on a plane, beside an in-process ``scipy.optimize.least_squares`` fit of the plain per-point
   problem on the same data (9 parameters: sensor position and rotation vector, plane normal
   tilt and offset; default finite-difference Jacobian; only the call is timed, not reading or
   building the arrays): target at most 0.35 x.
5. Reading 2,000 poses x 484 points (968,000 points) with ``read_dataset``.

Wall-clock medians of several runs; one BLAS thread everywhere (as the solver's figures are
stated). The machine may be shared: the ratios, taken in the same run, are the figures. Every
command runs once before it is timed, with bytecode caching on (``PYTHONDONTWRITEBYTECODE``
unset), as an installed package has its ``.pyc`` files: otherwise each run compiles cellcal's
sources again (~140 ms) and the figure measures the compiler.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from synthetic import make_dataset  # noqa: E402

from cellcal.dataset import read_dataset, write_dataset  # noqa: E402
from cellcal.noise import NoiseModel  # noqa: E402

PYTHON = sys.executable
CELLCAL = str(Path(PYTHON).with_name("cellcal"))
SMALL = ROOT / "config" / "datasets" / "stripe-plane.jsonl"


def wall(cmd: list[str], repeat: int) -> float:
    """Median wall time (s) of running ``cmd`` (output discarded; a failure stops the script)."""
    times = []
    subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)  # warm
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=ROOT)
        times.append(time.perf_counter() - t0)
        if out.returncode not in (0, 3):
            sys.exit(f"{' '.join(cmd)} failed ({out.returncode}): {out.stderr.decode()[-500:]}")
    return statistics.median(times)


def plain_least_squares(ds) -> tuple[float, object]:
    """Time ``least_squares`` on the plain per-point plane problem of ``ds`` (s, result)."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    Rf = np.concatenate([np.repeat(s.flange.R[None], len(s.points), 0) for s in ds.samples])
    tf = np.concatenate([np.repeat(s.flange.t[None], len(s.points), 0) for s in ds.samples])
    p_sensor = np.concatenate([s.points for s in ds.samples])
    ref = ds.header.reference
    n0 = ref.normal / ref.normal[2]

    def residuals(x):
        R_fs = Rotation.from_rotvec(x[3:6]).as_matrix()
        p_flange = p_sensor @ R_fs.T + x[:3]
        p_base = np.einsum("kij,kj->ki", Rf, p_flange) + tf
        n = np.array([x[6], x[7], 1.0])
        return (p_base @ n - x[8]) / np.linalg.norm(n)

    x0 = np.concatenate([ds.header.initial.t, ds.header.initial.as_ur()[3:],
                         n0[:2], [ref.offset / np.linalg.norm(n0)]])
    residuals(x0)                                  # warm: first-call overheads not counted
    t0 = time.perf_counter()
    res = least_squares(residuals, x0)
    return time.perf_counter() - t0, res


def main() -> None:
    print("== start-up and whole-process figures (wall clock, medians)")
    base = wall([PYTHON, "-c", "import numpy"], 7)
    print(f"python -c 'import numpy':                 {base * 1000:7.0f} ms   (baseline)")
    help_s = wall([CELLCAL, "--help"], 7)
    print(f"cellcal --help:                           {help_s * 1000:7.0f} ms   "
          f"{help_s / base:.2f} x baseline (target <= 1.5)")
    small = wall([CELLCAL, "solve", str(SMALL)], 7)
    print(f"cellcal solve, 20 poses x 10 points:      {small * 1000:7.0f} ms   "
          f"{small / base:.2f} x baseline (target <= 2.5)")

    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "plane-500x400.jsonl"
        ds = make_dataset(kind="cloud", n_poses=500, n_points=400, seed=9,
                          noise=NoiseModel(1e-5, 3e-5, 2e-5))
        write_dataset(big, ds)
        n_points = sum(len(s.points) for s in ds.samples)
        process = wall([CELLCAL, "solve", str(big)], 3)
        fits = [plain_least_squares(read_dataset(big)) for _ in range(3)]
        ls_s = statistics.median(f[0] for f in fits)
        res = fits[0][1]
        truth = np.array(ds.header.truth["sensor_pose"])
        print(f"cellcal solve process, 500 poses, {n_points} points (plane): "
              f"{process * 1000:.0f} ms")
        print(f"scipy least_squares (plain per-point, 2-point Jacobian, trf): {ls_s * 1000:.0f} ms"
              f" ({res.nfev} evaluations, position error "
              f"{np.linalg.norm(res.x[:3] - truth[:3]) * 1000:.3f} mm)")
        print(f"  ratio {process / ls_s:.2f} (target <= 0.35)")
        from cellcal.solver import solve
        t0 = time.perf_counter()
        ds_read = read_dataset(big)
        t1 = time.perf_counter()
        result = solve(ds_read)
        t2 = time.perf_counter()
        print(f"  of which, in process: read_dataset {(t1 - t0) * 1000:.0f} ms, solve "
              f"{(t2 - t1) * 1000:.0f} ms ({result.iterations} iterations); the rest is "
              "starting Python, importing and printing")

        many = Path(tmp) / "plane-2000x484.jsonl"
        ds = make_dataset(kind="cloud", n_poses=2000, n_points=484, seed=10, tilt_deg=10.0)
        write_dataset(many, ds)
        n_points = sum(len(s.points) for s in ds.samples)
        t0 = time.perf_counter()
        read_dataset(many)
        print(f"read_dataset, 2,000 poses, {n_points} points: "
              f"{(time.perf_counter() - t0) * 1000:.0f} ms")


if __name__ == "__main__":
    main()
