"""``python -m wheelrail_env``: see :mod:`wheelrail_env.tools.cli`."""

import sys

from .tools.cli import main

sys.exit(main())
