"""The metrics' own percentile matches numpy's default method exactly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forestnav.metrics import percentile_linear


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=200),
    st.floats(0.0, 100.0),
)
def test_percentile_equals_numpy_linear_bit_for_bit(values: list[float], q: float) -> None:
    a = np.asarray(values)
    assert percentile_linear(a, q) == float(np.percentile(a, q))


def test_p95_of_one_to_twenty_interpolates_between_the_19th_and_20th() -> None:
    assert percentile_linear(np.arange(1.0, 21.0), 95.0) == pytest.approx(19.05, abs=1e-12)


def test_empty_array_is_refused() -> None:
    with pytest.raises(ValueError, match="empty"):
        percentile_linear(np.array([]), 95.0)
