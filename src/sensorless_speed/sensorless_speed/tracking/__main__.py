"""``python -m sensorless_speed.tracking [--doc FILE]``: the table of the laws' constants."""

import sys

from .constants import main

sys.exit(main())
