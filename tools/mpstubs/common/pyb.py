"""Stand-in for the parts of ``pyb`` board code uses on the Nicla Vision: LED, USB_VCP, UART.

USB_VCP/UART take every byte offered (a host that keeps up) and never receive; what is sent
goes to ``_paw.usb`` (a host file, decoded by ``tools/budget.py``), not to the heap, since the
firmware's CDC buffers are static C memory.
"""
import _paw


class LED:
    def __init__(self, n):
        if n not in (1, 2, 3):
            raise ValueError("LED(%d) doesn't exist" % n)
        self._on = False

    def on(self):
        self._on = True

    def off(self):
        self._on = False

    def toggle(self):
        self._on = not self._on

    def intensity(self, value=None):
        return 255 if self._on else 0


class USB_VCP:
    def __init__(self, id=0):
        pass

    def setinterrupt(self, char):
        pass

    def isconnected(self):
        return True

    def any(self):
        return False

    def send(self, data, timeout=5000):
        return _paw.usb_write(data)

    def write(self, data):
        return _paw.usb_write(data)

    def recv(self, data, timeout=5000):
        return 0 if not isinstance(data, int) else b""

    def read(self, nbytes=None):
        return None

    def readinto(self, buf, nbytes=None):
        return None

    def readline(self):
        return None


class UART(USB_VCP):
    def __init__(self, id, baudrate=9600, **kwargs):
        pass

    def init(self, baudrate=9600, **kwargs):
        pass

