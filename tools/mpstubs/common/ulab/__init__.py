"""Stand-in for the ``ulab`` package as OpenMV ships it (see ``numpy/__init__.py``)."""
import _profile

__version__ = _profile.ULAB_VERSION
