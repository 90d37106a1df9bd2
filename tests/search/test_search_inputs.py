"""Cost tables and thresholds that XLA:CPU would silently change are refused before a search."""

import jax
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.search import grover


@pytest.mark.parametrize("costs, dtype", [([0.0, -1e-320, 1.0, 2.0], np.float64),
                                          ([0.0, -1e-40, 1.0, 2.0], np.float32)])
def test_a_subnormal_cost_is_refused_not_flushed_to_zero(costs, dtype):
    # XLA on CPU flushes subnormals to 0: -1e-320 would tie with 0 and the minimum could be reported at 0
    with pytest.raises(ValueError, match=r"costs has a subnormal entry .* at index \(1,\)"):
        qg.grover_min(np.asarray(costs, dtype=dtype), jax.random.key(0))


def test_a_subnormal_threshold_is_refused():
    with pytest.raises(ValueError, match="threshold has a subnormal entry"):
        grover.check_threshold(5e-324)


def test_normal_tiny_costs_and_zeros_and_infinities_are_kept():
    costs = np.array([0.0, -np.finfo(np.float64).tiny, np.inf, 1.0])
    checked, tau = grover.check_costs(costs, np.inf, power_of_two=True)
    assert np.array_equal(np.asarray(checked), costs) and float(tau) == np.inf
    tiny32 = np.array([0.0, -np.finfo(np.float32).tiny, np.inf, 1.0], dtype=np.float32)
    assert np.array_equal(np.asarray(grover.check_costs(tiny32, np.inf)[0]), tiny32)
