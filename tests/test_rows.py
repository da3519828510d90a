"""The kernels' element-by-element row stores give NumPy's assignments."""

import numpy as np

from mca_gym.rows import copy_row, permute, put


def test_put_stores_a_tuple_as_a_row():
    a, expected = np.zeros((3, 4)), np.zeros((3, 4))
    put(a, 1, (1.5, -2.0, 3.25, 0.0))
    expected[1] = 1.5, -2.0, 3.25, 0.0
    np.testing.assert_array_equal(a, expected)
    ends = np.full((2, 2), -7, dtype=np.int64)
    put(ends, 0, (4, -1))
    np.testing.assert_array_equal(ends, [[4, -1], [-7, -7]])


def test_copy_row_copies_one_row_into_another():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(4, 2)), rng.normal(size=(3, 2))
    expected = a.copy()
    expected[2] = b[1]
    copy_row(a, 2, b, 1)
    np.testing.assert_array_equal(a, expected)


def test_permute_reorders_a_slice_in_place_as_fancy_indexing_does():
    rng = np.random.default_rng(1)
    for values in (rng.normal(size=9), rng.integers(0, 100, size=9)):
        order = rng.permutation(5)
        expected = values.copy()
        expected[2:7] = values[2:7][order]
        permute(values, 2, 7, order)
        np.testing.assert_array_equal(values, expected)
