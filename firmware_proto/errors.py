"""Error types of the protocol package.

Wire corruption is never an exception (the decoders count it); these errors are for
programming and file mistakes: a message that cannot be encoded, a payload handed to
``decode_payload`` with the wrong size, a malformed messages.toml.
"""


class ProtocolError(Exception):
    """Base of every firmware_proto error; the `hil` CLI prints it as one line."""


class SchemaError(ProtocolError):
    """messages.toml is malformed; the message names the file, message and key."""


def encode_error(msg, exc: Exception) -> ProtocolError:
    """Turn a struct/TypeError from packing ``msg`` into an error naming the bad field.

    Packing is one C call over all fields, so on failure the fields are checked one by
    one here to say which of them is at fault.
    """
    for name, ftype, count in msg.FIELDS:
        value = getattr(msg, name)
        base = ftype.split("<")[0].split("[")[0]
        if ftype.startswith("bytes"):
            if not isinstance(value, (bytes, bytearray, memoryview)):
                return ProtocolError(f"{msg.NAME}.{name}: expected bytes, got {type(value).__name__}")
            if len(value) > count:
                return ProtocolError(f"{msg.NAME}.{name}: {len(value)} bytes, at most {count} allowed")
            continue
        fixed_length = ftype.split("[")[-1].rstrip("]").isdigit() if "[" in ftype else True
        values = [value] if "[" not in ftype else value
        if "[" in ftype and fixed_length:
            try:
                n = len(value)
            except TypeError:
                return ProtocolError(f"{msg.NAME}.{name}: expected {count} values of {base}, got {value!r}")
            if n != count:
                return ProtocolError(f"{msg.NAME}.{name}: expected {count} values of {base}, got {n}")
        for v in values:
            if base == "f32":
                if not isinstance(v, (int, float)):
                    return ProtocolError(f"{msg.NAME}.{name}: {v!r} is not a number")
                continue
            if not isinstance(v, int):
                return ProtocolError(f"{msg.NAME}.{name}: {v!r} is not an integer")
            bits = int(base[1:])
            lo, hi = (0, 2**bits - 1) if base[0] == "u" else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
            if not lo <= v <= hi:
                return ProtocolError(f"{msg.NAME}.{name}: {v} out of range {lo}..{hi} for {base}")
    return ProtocolError(f"{msg.NAME}: cannot encode ({exc})")
