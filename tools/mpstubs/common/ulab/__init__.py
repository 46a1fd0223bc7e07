"""Stand-in for the ``ulab`` package as OpenMV ships it (see ``numpy.py``)."""
import _profile

__version__ = _profile.ULAB_VERSION
