"""The emulator is never kinder than the board: what fails on the board fails here too.

Sources: the MicroPython unix port of the venv (``.venv/bin/micropython``, v1.29) for the
language and standard modules (``dir()`` of each, and the calls below run on it: see
``test_board_name_lists_are_micropythons_own``); ``openmv_api.md`` section 5 and
``extmod/modtime.c`` for ``time``; ``openmv/openmv:src/omv/modules/py_tf.c``
(``py_tf_regression`` casts the array's items to ``float *``) for ``tf.regression``;
``src/omv/modules/py_image.c`` (``py_image_get_pixel``/``set_pixel``) for pixels.
"""

import array
import subprocess
import textwrap
from pathlib import Path

import pytest

from host_emulator import mp_subset, runner
from host_emulator.openmv import image, tf, utime

ROOT = Path(__file__).resolve().parents[1]
MICROPYTHON = ROOT / ".venv" / "bin" / "micropython"
TERRAIN = str(ROOT / "models" / "terrain.tflite")


def run_board(tmp_path, code):
    script = tmp_path / "main.py"
    script.write_text(textwrap.dedent(code))
    sent = bytearray()
    result = runner.run(str(script), on_tx=lambda data, t_us: sent.extend(data))
    return result, sent.decode("latin-1").replace("\r\n", "\n").strip().splitlines()


def outcome(tmp_path, expr):
    """What board code gets from evaluating ``expr``: 'ok' or 'ExceptionName: text'."""
    result, out = run_board(tmp_path, """
        import array, collections, hashlib, json, math, struct
        try:
            %s
            print("ok")
        except Exception as e:
            print("%%s: %%s" %% (type(e).__name__, e))
    """ % expr)
    assert result.exit_code == 0, result.error
    return out[-1]


@pytest.mark.skipif(not MICROPYTHON.is_file(), reason=".venv/bin/micropython absent")
def test_board_name_lists_are_micropythons_own():
    """Every name board code may use exists in real MicroPython (the lists are not kinder)."""
    modules = sorted(mp_subset.MP_MEMBERS)
    code = "import builtins\nprint(' '.join(dir(builtins)))\n" + "".join(
        "import %s\nprint(' '.join(dir(%s)))\n" % (m, m) for m in modules)
    lines = subprocess.run([str(MICROPYTHON), "-c", code], capture_output=True, text=True,
                           timeout=30, check=True).stdout.splitlines()
    assert mp_subset.MP_BUILTINS <= set(lines[0].split())
    for name, line in zip(modules, lines[1:]):
        assert set(mp_subset.MP_MEMBERS[name].split()) <= set(line.split()), name


# Outcomes on the board: ``expected`` is the unix port's (see
# test_the_expressions_have_these_outcomes_on_micropython); CPython's NameError text differs.
FAILS = [
    ("format(1, '02d')", "NameError: name 'format' isn't defined"),
    ("vars()", "NameError: name 'vars' isn't defined"),
    ("FileNotFoundError", "NameError: name 'FileNotFoundError' isn't defined"),
    ("print('x', flush=True)", "TypeError: "),
    ("round(1.25, ndigits=1)", "TypeError: function doesn't take keyword arguments"),
    ("sum([1, 2], start=1)", "TypeError: function doesn't take keyword arguments"),
    ("pow(2, 3, mod=5)", "TypeError: function doesn't take keyword arguments"),
    ("iter(lambda: 1, 1)", "TypeError: function takes 1 positional arguments but 2 were given"),
    ("collections.defaultdict(list)", "AttributeError: "),
    ("struct.Struct('<h')", "AttributeError: "),
    ("struct.pack('<?', True)", "ValueError: bad typecode"),
    ("math.prod([1, 2])", "AttributeError: "),
    ("json.dumps({'a': 1}, indent=2)", "TypeError: "),
    ("json.dumps({'a': 1}, sort_keys=True)", "TypeError: "),
    # separators is keyword-only: MP_ARG_KW_ONLY in extmod/modujson.c@v1.19, modjson.c@v1.24.0
    ("json.dumps({'a': 1}, (',', ':'))", "TypeError: "),
    ("json.loads('[NaN]')", "ValueError: syntax error in JSON"),
    ("array.array('h', [1]).itemsize",
     "AttributeError: 'array' object has no attribute 'itemsize'"),
    ("array.array('h', [1]).tobytes()",
     "AttributeError: 'array' object has no attribute 'tobytes'"),
    ("array.array('u')", "ValueError: bad typecode"),
    ("hashlib.sha256(b'a').hexdigest()", "AttributeError: "),
]

WORKS = [
    "assert bytes(array.array('h', [1, -1])) == b'\\x01\\x00\\xff\\xff'",
    "assert json.dumps({'a': [1, None]}, separators=(',', ':')) == '{\"a\":[1,null]}'",
    "assert json.loads(b'{\"a\": 1.5}') == {'a': 1.5}",
    "assert struct.unpack_from('<hB', b'\\x01\\x00\\x07', 0) == (1, 7)",
    "assert round(2.5) == 2 and sum([1, 2], 3) == 6 and math.isclose(1.0, 1.0)",
    "import ustruct, ujson, uarray; assert ustruct is struct and ujson is json",
    "assert hashlib.sha256(b'a').digest()[:2] == bytes([0xCA, 0x97])",
]


@pytest.mark.parametrize("expr, expected", FAILS)
def test_cpython_only_builtins_and_members_fail_as_on_the_board(tmp_path, expr, expected):
    # expected: the unix port's outcome; CPython's NameError text differs, so only its kind
    got = outcome(tmp_path, expr)
    prefix = "NameError: " if expected.startswith("NameError") else expected
    assert got.startswith(prefix), got


@pytest.mark.parametrize("expr", WORKS)
def test_what_micropython_has_still_works(tmp_path, expr):
    assert outcome(tmp_path, expr) == "ok"


def _on_micropython(exprs):
    """The outcome of each expression on the real interpreter, as ``outcome`` gives it."""
    code = "import array, collections, hashlib, json, math, struct\n" + "".join(
        "try:\n    %s\n    print('ok')\nexcept Exception as e:\n"
        "    print('%%s: %%s' %% (type(e).__name__, e))\n" % expr for expr in exprs)
    out = subprocess.run([str(MICROPYTHON), "-c", code], capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == len(exprs), out.stdout
    return dict(zip(exprs, lines))


def test_the_expressions_have_these_outcomes_on_micropython():
    """The lists above are the interpreter's, not a reading of it: each expression is run on
    the MicroPython unix port too (the emulator tests above check board code gets the same)."""
    got = _on_micropython([e for e, _ in FAILS] + WORKS)
    wrong = {e: got[e] for e, want in FAILS if not got[e].startswith(want)}
    wrong.update({e: got[e] for e in WORKS if got[e] != "ok"})
    assert not wrong, wrong


def test_tracebacks_name_micropython_exception_kinds(tmp_path):
    # CPython raises FileNotFoundError; MicroPython has only OSError
    result, _ = run_board(tmp_path, "open('/missing.txt')\n")
    assert result.exit_code == 1
    assert result.error.splitlines()[-1].startswith("OSError: ")


def test_time_ms_and_us_calls_take_ints_only(dev):
    # modtime.c uses mp_obj_get_int: "can't convert float to int" on the board
    for call in (lambda: utime.sleep_ms(1.5), lambda: utime.sleep_us(2.5),
                 lambda: utime.ticks_add(utime.ticks_ms(), 0.5)):
        with pytest.raises(TypeError, match="can't convert float to int"):
            call()
    t0 = dev.now_us()
    utime.sleep(0.0015)             # sleep takes floats
    utime.sleep_ms(True)            # bools are ints
    assert dev.now_us() - t0 == pytest.approx(2500, abs=50)


def test_regression_reads_the_array_memory_as_float32(dev44):
    model = tf.load(TERRAIN)
    n = model.input_width()
    floats = array.array("f", [1.0] * n)
    as_ints = array.array("i", bytes(floats))      # the same 4-byte patterns, typecode 'i'
    assert model.regression(as_ints) == model.regression(floats)
    # value-converting array('i', [1] * n) would equal the floats; the board reads bits
    assert model.regression(array.array("i", [1] * n)) != model.regression(floats)
    with pytest.raises(NotImplementedError, match=r"array\('h'\)"):
        model.regression(array.array("h", [1] * n))


def test_get_pixel_rgbtuple_goes_through_rgb565_for_every_format(dev):
    # py_image_get_pixel (openmv/openmv src/omv/modules/py_image.c): GRAYSCALE with
    # rgbtuple=True is COLOR_GRAYSCALE_TO_RGB565 then the 5/6/5 -> 8-bit expansion
    gray = image.Image(4, 2, image.GRAYSCALE)
    gray.set_pixel(1, 1, 128)
    assert gray.get_pixel(1, 1) == 128
    assert gray.get_pixel(1, 1, rgbtuple=True) == (132, 130, 132)
    rgb = image.Image(4, 2, image.RGB565)
    rgb.set_pixel(0, 0, (255, 0, 0))
    assert rgb.get_pixel(0, 0) == (255, 0, 0)
    assert rgb.get_pixel(0, 0, rgbtuple=False) == 0xF800


def test_pixel_coordinates_and_colours_must_be_ints(dev):
    # mp_obj_get_int in get_pixel/set_pixel and py_helper_keyword_color
    img = image.Image(4, 2, image.GRAYSCALE)
    for call in (lambda: img.get_pixel(1.0, 0), lambda: img.set_pixel(0, 1.5, 3),
                 lambda: img.set_pixel(0, 0, 200.0), lambda: img.set_pixel(0, 0, (1.0, 2, 3))):
        with pytest.raises(TypeError, match="can't convert float to int"):
            call()
    assert img.set_pixel(True, 1, 7).get_pixel(1, 1) == 7


def test_stream_write_needs_a_buffer_and_delay_an_int(tmp_path):
    """pyb stream write goes through mp_get_buffer_raise; pyb.delay takes an int
    (mp_obj_get_int)."""
    from host_emulator import runtime
    from host_emulator.openmv import pyb
    previous = runtime.device()
    runtime.set_device(runtime.Device("4.4"))
    try:
        vcp = pyb.USB_VCP()
        with pytest.raises(TypeError, match="object with buffer protocol required"):
            vcp.write([1, 2])
        assert vcp.write(b"ok") == 2 and vcp.write(bytearray(3)) == 3
        with pytest.raises(TypeError, match="can't convert float to int"):
            pyb.delay(1.5)
    finally:
        runtime.set_device(previous)


def test_slice_cannot_be_called_but_is_a_type(tmp_path):
    # py/objslice.c: no make_new on any supported release ("can't create 'slice' instances")
    from host_emulator import runner
    script = tmp_path / "main.py"
    script.write_text("""
s = [1, 2, 3, 4][1:3]
try:
    slice(1, 2)
except TypeError as e:
    print("TypeError", e)
class C:
    def __getitem__(self, k):
        return isinstance(k, slice)
print(C()[1:2])
""")
    out = []
    res = runner.run(str(script), on_tx=lambda data, t: out.append(bytes(data)))
    assert res.exit_code == 0, res.error
    assert b"".join(out).split(b"\r\n")[:2] == [b"TypeError can't create 'slice' instances",
                                                b"True"]
