"""`hil bench` benchmarks; each module defines register(subparsers)."""
