"""Hypothesis strategies for messages, built from each class's FIELDS."""

from hypothesis import strategies as st

from firmware_proto import messages


def _scalar(base: str):
    if base == "f32":
        return st.floats(width=32, allow_nan=False, allow_infinity=False)
    bits = int(base[1:])
    if base[0] == "u":
        return st.integers(0, 2**bits - 1)
    return st.integers(-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)


def message_of(cls):
    kwargs = {}
    for name, ftype, count in cls.FIELDS:
        if ftype.startswith("bytes"):
            kwargs[name] = st.binary(max_size=count)
            continue
        base = ftype.split("[")[0]
        kwargs[name] = st.tuples(*[_scalar(base)] * count) if "[" in ftype else _scalar(base)
    return st.builds(cls, **kwargs)


any_message = st.sampled_from(messages.MESSAGES).flatmap(message_of)
frame_header = st.tuples(st.integers(0, 0xFFFF), st.integers(0, 0x0F))  # seq, compatible flags
