"""The per-sample steps of the tracking methods (``frequency``, ``frequency_rls``,
``flux_pll``), once, in plain floats and tuples.

Every function here is written so that numba compiles it unchanged
(:mod:`sensorless_speed.kernels` does, for the compiled kernel) and Python runs it as it
is (the estimators' float path, without numba). There is no second (numpy) copy:
changing a law is one edit.

- :mod:`.constants`: the laws' constants, each with its unit;
- :mod:`.frontend`: per signal, offset, positive-sequence filter, rotation rate and
  weight, the harmonic comb and the ripple canceller at low speed; ``frequency_step``;
- :mod:`.speed_law`: the type-2 speed law (alpha-beta tracker or straight-line RLS)
  and its bandwidth from the rates' measured noise;
- :mod:`.flux_observer`: flux_pll's observer, DC rejection, dead-time compensation and
  PLL; ``flux_pll_step``;
- :mod:`.model_observer`: hybrid's model observer and its fusion with the parameter-free
  rate; ``hybrid_step``.

The names of all five are handed on here (``tracking.BW_FRACTION``,
``tracking.frequency_step``), as the estimators and the tests use them.
"""

from __future__ import annotations

from . import constants, flux_observer, frontend, model_observer, speed_law
from .constants import *  # noqa: F403
from .flux_observer import *  # noqa: F403
from .frontend import *  # noqa: F403
from .model_observer import *  # noqa: F403
from .speed_law import *  # noqa: F403

#: The modules whose functions the kernel compiles (each names them in its COMPILED),
#: and whose sources key the kernel's disk cache.
COMPILED_MODULES = (frontend, speed_law, flux_observer, model_observer)
#: Every compiled function's name.
COMPILED = frontend.COMPILED + speed_law.COMPILED + flux_observer.COMPILED + model_observer.COMPILED
#: The modules whose sources the compiled kernel depends on.
SOURCE_MODULES = (constants, *COMPILED_MODULES)


def holders(name: str) -> list:
    """The modules that hold the constant ``name`` (each module that uses a constant
    imports it): an experiment that changes one sets it in all of them (the float path
    then runs with it; the compiled kernel keeps the values it was compiled with)."""
    import sys

    here = sys.modules[__name__]
    return [m for m in (here, *SOURCE_MODULES) if name in vars(m)]
