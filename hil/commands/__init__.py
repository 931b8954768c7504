"""Top-level `hil` subcommands; each module defines register(subparsers)."""
