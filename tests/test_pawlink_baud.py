"""pawlink's USB baud against the emulated board, per release (issue 11, point 7).

At 921600 baud OpenMV 4.x puts USB_VCP in IDE debug mode (``usbd_cdc_interface.c``: reads return
nothing, writes are not sent) and OpenMV 5.0 hands the port to the OpenMV protocol
(``protocol/omv_protocol_channel_stmusb.c@v5.0.0``: host bytes go to the protocol, so a
request gets no answer). pawlink's old default (921600) therefore gets no hello from a board;
its default now is ``DEFAULT_BAUD`` (115200), where the paw answers.
"""
import time

import pytest
import serial

from host_emulator.profiles import NAMES as PROFILES
from tests.helpers import emulator_on_pty
from tools import pawlink
from tools.pawlink.connection import DEFAULT_BAUD, NoHello



@pytest.fixture(params=PROFILES)
def emulator(request):
    pty, proc = emulator_on_pty(["board/main.py", "--firmware", request.param, "--seconds",
                                 "40"])
    yield request.param, pty
    proc.kill()
    proc.wait()


def _hello(pty, **options):
    conn = pawlink.Connection(pty, hello_timeout=4, reconnect=False, **options)
    try:
        for _ in conn.messages():
            return conn.decoder.hello
    finally:
        conn.close()


def test_default_baud_gets_the_hello_and_921600_does_not(emulator):
    profile, pty = emulator
    assert DEFAULT_BAUD not in (921600, 12000000)
    with serial.Serial(pty, 921600, timeout=0.5) as port:
        time.sleep(1.0)
        heard = port.read(65536)
    if profile == "5.0":
        assert heard                       # USB_VCP writes still go out under the protocol
    else:
        assert heard == b""                # IDE debug mode: nothing is sent
    with pytest.raises(NoHello):
        _hello(pty, baudrate=921600)       # the request went to the IDE / protocol parser
    hello = _hello(pty)                    # the default
    assert hello is not None and hello["profile"].startswith(profile), hello
