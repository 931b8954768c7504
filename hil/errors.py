"""Error types shared by the harness. Every user-facing error derives from HilError,
so the CLI can print it without a traceback; messages name the file, key, frame or
sample at fault."""


class HilError(Exception):
    """Base of every error the `hil` CLI reports as a one-line message."""
