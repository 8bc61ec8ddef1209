"""``python -m mjdob``: the command line (see :mod:`mjdob.cli`)."""
import sys

from .cli import main

sys.exit(main())
