"""``ulab.scipy``: the ``signal``, ``linalg`` and ``special`` parts the firmware ships
(``code/scipy/`` of ``v923z/micropython-ulab`` 6.x). ``optimize`` is not emulated."""

from host_emulator.openmv.ulab.scipy import linalg, signal, special  # noqa: F401
