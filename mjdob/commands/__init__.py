"""The commands of ``mjdob`` (see :mod:`mjdob.cli`), a module per group: each has
``register(sub)``, which adds its subparsers with ``set_defaults(fn=cmd_...)``, and the
``cmd_*`` functions, which take the parsed arguments and return the exit code.
:mod:`mjdob.commands.common` holds what several of them use."""
