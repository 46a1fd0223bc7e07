"""Shared fixtures: a fresh emulated device per test, for one or both firmware profiles."""
import pytest

from host_emulator import runtime


def _fresh(profile):
    previous = runtime.device()
    yield runtime.set_device(runtime.Device(profile))
    runtime.set_device(previous)


@pytest.fixture(params=["4.4", "4.6"])
def dev(request):
    yield from _fresh(request.param)


@pytest.fixture
def dev44():
    yield from _fresh("4.4")


@pytest.fixture
def dev46():
    yield from _fresh("4.6")
