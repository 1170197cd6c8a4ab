"""``python -m berthjax.cli``: the same entry point as the ``berthjax`` console script."""

import sys

from . import main

sys.exit(main())
