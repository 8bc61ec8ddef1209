"""The CLI's commands, one module per command group, each with ``register(sub)`` adding
its subparsers (``set_defaults(fn=...)``); :mod:`mjdob.cli` builds the parser from them."""
