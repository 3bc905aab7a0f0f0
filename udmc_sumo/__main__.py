"""``python -m udmc_sumo`` is the same as the ``udmc-sumo`` command."""

import sys

from udmc_sumo.cli import main

sys.exit(main())
