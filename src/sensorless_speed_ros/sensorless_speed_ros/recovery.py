"""Kept for imports: the recovery lives in :mod:`sensorless_speed_ros.bag.recovery`."""

import sys

from .bag import recovery as _recovery

sys.modules[__name__] = _recovery
