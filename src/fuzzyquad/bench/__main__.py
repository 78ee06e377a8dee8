"""``python -m fuzzyquad.bench``: see :mod:`fuzzyquad.bench.command`."""

import sys

from .command import main

sys.exit(main())
