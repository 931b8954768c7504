"""Suite-wide settings.

Hypothesis draws its examples from a fixed seed, so a fresh clone (CI keeps no example database)
runs the same examples as every developer's machine and a failure reproduces anywhere.
`HYPOTHESIS_PROFILE=explore` draws new examples each run, to search further."""

import os

from hypothesis import settings

settings.register_profile("deterministic", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))
