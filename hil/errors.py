"""Error types shared by the harness. Every user-facing error of hil derives from HilError
(vision's from VisionError), so the CLI can print it without a traceback; messages name the
file, key, frame or sample at fault."""

from vision.errors import VisionError


class HilError(Exception):
    """Base of every error the `hil` CLI reports as a one-line message."""


# The errors a bad input raises below the CLI: the harness's own and vision's (vision does not
# know hil, so its errors have their own base). Catch this tuple wherever vision code is called.
INPUT_ERRORS: tuple[type[Exception], ...] = (HilError, VisionError)
