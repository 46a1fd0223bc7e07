"""pawlink: the robot-side client of the TRACE Paw (docs/pawlink.md).

``pawlink.open(port)`` gives an iterable of typed messages with device and host times;
``python -m tools.pawlink {decode,monitor,record,serve}`` is the command line.
"""
from tools.pawlink.api import Paw, open
from tools.pawlink.clock import ClockMap
from tools.pawlink.connection import Connection, NoHello, ProtocolMismatch
from tools.pawlink.decoder import Decoder, Message

__all__ = ["ClockMap", "Connection", "Decoder", "Message", "NoHello", "Paw", "ProtocolMismatch",
           "open"]
