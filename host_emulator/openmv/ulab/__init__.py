"""Emulated ``ulab`` (``v923z/micropython-ulab``) as the OpenMV firmware ships it.

Board code does ``from ulab import numpy as np`` and ``from ulab import utils``; the emulator
core maps the name ``ulab`` to this package. ``ulab.__version__`` follows the current device's
profile (``host_emulator.profiles``: "5.1.1-2D-c" for 4.4, "6.7.3-4D" for 4.6,
"6.12.0-4D" for 5.0), read at call
time. ``docs/ulab.md`` lists what is emulated and what deliberately fails.
"""

from host_emulator.openmv.ulab import numpy, scipy, utils  # noqa: F401
from host_emulator.openmv.ulab._ndarray import from_numpy, to_numpy  # noqa: F401  (host side)


def __getattr__(name):
    if name == "__version__":
        from host_emulator import runtime
        return runtime.device().profile.ulab_version
    raise AttributeError("'module' object has no attribute '%s'" % name)
