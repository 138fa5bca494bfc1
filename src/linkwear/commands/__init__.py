"""Subcommands of the ``linkwear`` command line beyond ``evaluate``: one module per command group.

Each module listed in :data:`MODULES` defines ``register(subparsers)``, which adds its subparser(s) with
``set_defaults(func=...)``; the function takes the parsed arguments and returns the exit status.
"""

MODULES = (
    "verify",
    "sensitivity",
    "optimize",
    "draw",
    "reproduce",
    "walkers",
    "walker",
    "clearance",
    "materials",
    "service",
    "export",
    "explore",
)
