"""After a deploy: the board's hard reset has run the new ``main.py``; ask it for its hello.

    print(hello("/dev/ttyACM0"))     # hello: firmware 1.1.0, profile 4.4.2 tf, models: ...

The request and the answer are the paw's link protocol (``tools.pawlink``, the firmware's own
wire file), sent and read with pyserial on the port mpremote released.
"""
import time

#: baud for the host's own serial opens: any rate but the ones that hand the USB CDC to another
#: protocol (921600 and 12000000 on 4.x: OpenMV IDE debug mode, ``usbd_cdc_interface.c``;
#: 921600 on 5.0: the OpenMV protocol, ``protocol/omv_protocol.h@v5.0.0``); 1200 resets the
#: board into its bootloader (``MICROPY_HW_USB_CDC_1200BPS_TOUCH``). USB ignores it otherwise.
HOST_BAUD = 115200


def hello_request(seq=0):
    """A REQ_HELLO frame with no 0x03 byte in it: while main.py runs, USB_VCP(0) is attached to
    the REPL with Ctrl-C as its interrupt character (``usbd_cdc_receive``; ``pyexec.c`` sets
    it), so a 0x03 from the host raises KeyboardInterrupt in the firmware. The host picks the
    sequence number, so it can always pick one whose frame (CRC included) avoids 0x03."""
    from tools.pawlink.protocol import P, encode

    for k in range(seq, seq + 0x10000):
        frame = encode(P.REQUEST, k & 0xFFFF, 0, bytes([P.REQ_HELLO]))
        if 3 not in frame:
            return bytes(frame)
    raise AssertionError("every hello request contains 0x03")


def hello(port, wait_s=10.0):
    """Wait for the port to come back after the hard reset, ask the running firmware for a
    hello and describe it."""
    import serial

    end = time.monotonic() + wait_s
    ser = None
    while ser is None and time.monotonic() < end:
        try:
            ser = serial.Serial(port, HOST_BAUD, timeout=0.2)
        except (serial.SerialException, OSError):
            time.sleep(0.2)         # re-enumerating after the reset
    if ser is None:
        return "the port did not come back within %.0f s of the reset" % wait_s
    with ser:
        time.sleep(0.5)             # let main.py reach its loop
        ser.write(hello_request())
        text = read_hello(iter(lambda: ser.read(4096) if time.monotonic() < end else b"", b""))
    return text or "no hello message within %.0f s after the reset (is main.py running? " \
        "watch the board's LED, or python -m tools.pawlink)" % wait_s


def read_hello(chunks):
    """The first hello message in the byte ``chunks`` as one line, or None."""
    from tools.pawlink.decoder import Decoder

    dec = Decoder()
    for data in chunks:
        for msg in dec.feed(data):
            if msg.kind == "hello":
                f = msg.fields
                models = ", ".join("%s %s.." % (k, v[:12]) for k, v in sorted(f["models"].items()))
                return "hello: firmware %s, profile %s, models: %s; terrain labels %s" % (
                    f["fw_version"], f["profile"], models or "none", "/".join(f["labels"]))
    return None
