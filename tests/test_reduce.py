"""The short-axis reductions of the batched environments give numpy's values exactly."""

from __future__ import annotations

import numpy as np
import pytest

from slung.infra._reduce import max_last, min_last


@pytest.mark.parametrize("shape", [(7, 2), (4096, 3), (5, 3, 15), (6, 40), (1, 1), (3,)])
def test_min_and_max_over_the_last_axis_equal_numpy(shape):
    a = np.random.default_rng(0).normal(size=shape).astype(np.float32)
    np.testing.assert_array_equal(min_last(a), a.min(axis=-1))
    np.testing.assert_array_equal(max_last(a), a.max(axis=-1))
    assert min_last(a).dtype == a.dtype


def test_a_nan_propagates_as_in_numpy():
    a = np.array([[1.0, np.nan, 0.0], [2.0, 3.0, 1.0]])
    np.testing.assert_array_equal(min_last(a), [np.nan, 1.0])
    np.testing.assert_array_equal(max_last(a), [np.nan, 3.0])


def test_an_empty_axis_raises_as_numpy_does():
    with pytest.raises(ValueError):
        min_last(np.zeros((4, 0)))
