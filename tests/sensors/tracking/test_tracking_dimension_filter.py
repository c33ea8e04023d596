import numpy as np
import pytest

from sensors.tracking.dimension_filter import DimensionFilter, dimension_gain


def test_gain_reproduces_thesis_example():
    assert dimension_gain(0.99, 20) == pytest.approx(0.2057, abs=5e-5)


def test_gain_reaches_accuracy_after_n_cycles():
    g = dimension_gain(0.9, 7)
    f = DimensionFilter(g)
    f.update(np.array([0.0, 0.0]))
    for _ in range(7):
        out = f.update(np.array([2.0, 4.0]))
    np.testing.assert_allclose(out, [0.9 * 2.0, 0.9 * 4.0], rtol=1e-12)


def test_filter_follows_down_as_well_as_up():
    f = DimensionFilter(0.5)
    np.testing.assert_array_equal(f.update(np.array([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0])
    np.testing.assert_allclose(f.update(np.array([3.0, 2.0, 1.0])), [2.0, 2.0, 2.0])
    np.testing.assert_allclose(f.value, [2.0, 2.0, 2.0])


@pytest.mark.parametrize("acc,n", [(0.0, 3), (1.0, 3), (float("nan"), 3), (0.5, 0), (0.5, 2.5)])
def test_gain_rejects_bad_input(acc, n):
    with pytest.raises(ValueError, match="dimension_gain"):
        dimension_gain(acc, n)


def test_filter_rejects_bad_input():
    with pytest.raises(ValueError, match="DimensionFilter.gain"):
        DimensionFilter(1.5)
    f = DimensionFilter(0.2)
    with pytest.raises(ValueError, match="DimensionFilter.measured"):
        f.update(np.array([np.nan, 1.0]))
    f.update(np.array([1.0, 1.0]))
    with pytest.raises(ValueError, match="shape"):
        f.update(np.array([1.0, 1.0, 1.0]))
