"""``python -m quad_bringup.faults``: the same as ``quad faults``."""

import sys

from quad_bringup.faults.command import main

sys.exit(main())
