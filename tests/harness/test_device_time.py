"""The u32 device-time unwrap: the streaming form equals the reference on every kind of step."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.host.device_time import U32Unwrap, unwrap_u32

HALF = 1 << 31


def _stream(raw):
    unwrap = U32Unwrap()
    return [unwrap(r) for r in raw]


def test_a_wrap_forward_continues_the_count():
    raw = [2**32 - 10_000, 2**32 - 5_000, 5_000, 10_000]
    expected = [2**32 - 10_000, 2**32 - 5_000, 2**32 + 5_000, 2**32 + 10_000]
    assert unwrap_u32(raw).tolist() == expected
    assert _stream(raw) == expected


def test_half_the_range_is_a_backward_step_in_both_forms():
    # exactly 2^31 apart is the boundary: both forms call it a step back (the rule of the module)
    assert unwrap_u32([0, HALF]).tolist() == [0, -HALF] == _stream([0, HALF])
    assert unwrap_u32([HALF, 0]).tolist() == [HALF, 0] == _stream([HALF, 0])
    assert unwrap_u32([0, HALF - 1]).tolist() == [0, HALF - 1] == _stream([0, HALF - 1])


def test_peek_is_what_the_next_timestamp_would_unwrap_to_without_taking_it():
    unwrap = U32Unwrap()
    assert unwrap.peek(7) == 7
    for raw in (2**32 - 100, 50, 2**32 - 10, 400):
        peeked = unwrap.peek(raw)
        assert unwrap.peek(raw) == peeked  # does not advance
        assert unwrap(raw) == peeked


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 2**32 - 1), min_size=1, max_size=40))
def test_streaming_equals_the_reference(raw):
    assert _stream(raw) == unwrap_u32(np.array(raw, dtype=np.uint32)).tolist()
