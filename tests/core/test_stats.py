"""``cellcal.stats.median`` gives what ``np.median`` gives, without importing ``numpy.ma``."""

import subprocess
import sys

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cellcal.stats import median


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 6), st.integers(1, 7)),
              elements=st.floats(-1e6, 1e6)), st.sampled_from([None, 0, 1]))
def test_median_matches_numpy(a, axis):
    assert np.array_equal(median(a, axis=axis), np.median(a, axis=axis))


def test_median_of_nothing_is_nan():
    assert np.isnan(median([]))


def test_a_solve_imports_neither_numpy_ma_nor_numpy_random():
    code = ("import sys; from cellcal.dataset import read_dataset; from cellcal.solver import "
            "solve; solve(read_dataset('config/datasets/stripe-plane.jsonl')); "
            "print(sorted(m for m in sys.modules if m in ('numpy.ma', 'numpy.random')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
