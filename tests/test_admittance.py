"""The dead-band viscous law, eq. (18)-(19)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hgcli.core.admittance import deadband_velocity

comp = st.floats(-100.0, 100.0, allow_nan=False)
vec3 = st.tuples(comp, comp, comp).map(np.array)


def test_eq18_by_hand() -> None:
    # f = (0, 13, 0) N, f_r = 3 N, b = 200 N s/m: v = (13 - 3) / 200 = 0.05 m/s along y.
    np.testing.assert_allclose(
        deadband_velocity(np.array([0.0, 13.0, 0.0]), 3.0, 200.0), [0.0, 0.05, 0.0]
    )
    # Oblique: |f| = 5 (3, 4, 0), f_r = 1, b = 2: v = f (5 - 1) / (2 * 5) = (1.2, 1.6, 0).
    np.testing.assert_allclose(
        deadband_velocity(np.array([3.0, 4.0, 0.0]), 1.0, 2.0), [1.2, 1.6, 0]
    )


def test_eq19_below_threshold_no_motion() -> None:
    np.testing.assert_array_equal(deadband_velocity(np.array([0.1, 0.2, 0.2]), 0.4, 2.0), 0.0)


@given(vec3, st.floats(0.0, 20.0), st.floats(0.1, 1000.0))
def test_properties(f, threshold, damping) -> None:
    v = deadband_velocity(f, threshold, damping)
    n = np.linalg.norm(f)
    if n <= threshold:
        np.testing.assert_array_equal(v, 0.0)
    else:
        # Parallel to the command, magnitude (|f| - f_r) / b.
        np.testing.assert_allclose(np.linalg.norm(v), (n - threshold) / damping, rtol=1e-9)
        np.testing.assert_allclose(np.cross(v, f), 0.0, atol=1e-9 * max(1.0, n * np.linalg.norm(v)))
        assert np.dot(v, f) > 0


def test_zero_command_zero_velocity() -> None:
    np.testing.assert_array_equal(deadband_velocity(np.zeros(3), 0.0, 1.0), 0.0)
