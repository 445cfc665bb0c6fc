"""quad_common.mathops: the batch's rows of per-member values."""

import numpy as np

from quad_common.mathops import stack_rows


def test_rows_of_equal_arrays_and_of_a_number_for_every_member():
    a, b = np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0, 6.0])
    np.testing.assert_array_equal(stack_rows([a, b], (3,)), [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    np.testing.assert_array_equal(stack_rows([a, 7.0], (3,)), [[1.0, 2.0, 3.0], [7.0, 7.0, 7.0]])  # a law's constant
    np.testing.assert_array_equal(stack_rows([7.0, 8.0, 9.0], (3,)), [[7.0] * 3, [8.0] * 3, [9.0] * 3])  # not one row
    assert stack_rows([a > 2.0, b > 4.0], (3,)).dtype == bool


def test_without_a_shape_the_values_broadcast_to_their_common_shape():
    a = np.array([1.0, 2.0])
    np.testing.assert_array_equal(stack_rows([a, 3.0, np.array([4.0])]), [[1.0, 2.0], [3.0, 3.0], [4.0, 4.0]])
    np.testing.assert_array_equal(stack_rows([1.0, 2.0]), [1.0, 2.0])  # numbers stay numbers: one row
