"""OpenMV ``image`` module: what board code imports (``import image``), per profile.

Board code sees only the names its release has (``names/<profile>.json``, applied by
``_surface``); this module holds them and the ``Image`` class, whose methods are written, by
kind, in private modules:

- ``_pixfmt``: pixel formats, hints, pixel storage (RGB565 little-endian uint16, BINARY rows of
  uint32 words) and colour conversions; ``_framebuffer``: the one main frame buffer;
- ``_args``: argument parsing and validation (``py_helper.c``, per release);
- ``_image_to``: ``scale`` = ``crop``, ``copy``, ``to_grayscale``/``to_rgb565``/``to_bitmap``
  (``py_image_to``), resampled by ``_resample``: ``imlib_draw_image``'s walk as a pure function
  on arrays (also used by ``draw_image`` and by ``_model_input``, the model-input path of
  ``tf``/``ml``);
- ``_image_pixels`` (pixels, sequence protocol, ndarrays), ``_image_draw`` (``draw_*``),
  ``_image_lineop`` (``draw_image``, ``blend``, math operations), ``_image_filters``,
  ``_image_geometry``, ``_image_encode`` (``to_jpeg``, ``save``), ``_histogram`` (histogram and
  statistics objects): the methods, as functions of the image;
- ``_imlib``, ``_imlib_filters``, ``_draw``, ``_ellipse``, ``_blend``, ``_geometry``, ``_imageio``:
  imlib's algorithms on numpy arrays.

Memory: ``Image(w, h, fmt)``, ``copy()`` and ``copy=True`` results are charged to the modelled GC
heap (``dev.heap.alloc(n, 'image.Image', owner=img)``); snapshot images alias the one frame
buffer (:func:`framebuffer`); ``copy_to_fb=True`` puts the result there. Work is charged with
``dev.cost.image(output_pixels)``.

Host-only helpers (not on the board): :func:`pixels` (a numpy view of an image's pixels),
:func:`framebuffer`, :func:`image_size`, :func:`check_roi`, :func:`resample` / :func:`draw`,
:func:`model_input_pixels`, :func:`source_pixels`, :func:`gray_to_rgb565`, :func:`rgb565_to_gray`.
"""

import types

import numpy as np

from host_emulator import runtime
from host_emulator.openmv import (_args, _image_draw, _image_encode, _image_filters,
                                  _image_geometry, _image_lineop, _image_pixels, _image_to,
                                  _imageio, _pixfmt, _surface)
from host_emulator.openmv._framebuffer import FrameBuffer, framebuffer  # noqa: F401 (re-exported)
from host_emulator.openmv._framebuffer import fit_message as _fit_message
from host_emulator.openmv._histogram import (  # noqa: F401 (re-exported)
    histogram, histogram_of as _histogram_of, percentile_result, statistics_result)
from host_emulator.openmv._model_input import model_input_pixels  # noqa: F401 (re-exported)
from host_emulator.openmv._pixfmt import (  # noqa: F401 (re-exported: image.BINARY...)
    APPLY_COLOR_PALETTE_FIRST, AREA, BAYER, BICUBIC, BILINEAR, BINARY, CENTER,
    EXTRACT_RGB_CHANNEL_FIRST, GRAYSCALE, HMIRROR, JPEG, PALETTE_IRONBOW, PALETTE_RAINBOW, RGB565,
    SCALE_ASPECT_EXPAND, SCALE_ASPECT_IGNORE, SCALE_ASPECT_KEEP, TRANSPOSE, VFLIP, YUV422,
    gray_to_rgb565, image_size, pixels, rgb565_to_gray, source_pixels)
from host_emulator.openmv._pixfmt import BLACK_BACKGROUND as _BLACK_BACKGROUND
from host_emulator.openmv._resample import _WALKS, draw, resample  # noqa: F401 (re-exported)


def __getattr__(name):
    if name == "BLACK_BACKGROUND" and runtime.device().profile.black_background_hint:
        return _BLACK_BACKGROUND
    raise AttributeError("'module' object has no attribute '%s'" % name)


class Image:
    """``image.Image(w, h, pixformat, buffer=None, copy_to_fb=False)``.

    Pixels are zeroed and charged to the GC heap; ``buffer=`` wraps a writable buffer without
    copying; ``copy_to_fb=True`` places the image in the frame buffer.
    """

    def __init__(self, w, h=None, pixformat=None, buffer=None, copy_to_fb=False):
        dev = runtime.device()
        if isinstance(w, str):
            self._init_pixels(dev, *_imageio.read(dev, w), copy_to_fb=copy_to_fb)
            return
        if type(w).__name__ == "ndarray" and dev.profile.ulab_max_dims >= 3:
            self._init_pixels(dev, *_image_pixels.from_ndarray(w), buffer=buffer,
                              copy_to_fb=copy_to_fb)
            return
        if pixformat not in _pixfmt.FORMAT_NAMES or pixformat not in _pixfmt.profile_formats(dev):
            raise OSError("Unsupported type" if dev.profile.image_errors_v44
                          else "Pixel format is not set or unsupported")
        if pixformat not in _pixfmt.EMULATED:
            raise NotImplementedError("emulator: %s images are not emulated"
                                      % _pixfmt.FORMAT_NAMES[pixformat])
        if int(w) <= 0 or int(h) <= 0:
            raise OSError("Image width and height must be > 0")
        self._w, self._h, self._fmt = int(w), int(h), pixformat
        nbytes = image_size(self._w, self._h, pixformat)
        self._fb = False
        if buffer is not None:
            view = memoryview(buffer)
            if view.readonly or view.nbytes < nbytes:
                raise ValueError("buffer must be writable and hold %d bytes" % nbytes)
            self._store = buffer
        elif copy_to_fb:
            fb = framebuffer(dev)
            if nbytes > len(fb.store):
                raise OSError(_fit_message(dev))
            fb.store[:nbytes] = bytes(nbytes)
            fb.set(dev, self._w, self._h, pixformat)
            self._store, self._fb = fb.store, True
        else:
            dev.heap.alloc(nbytes, "image.Image", owner=self)
            self._store = bytearray(nbytes)

    def _init_pixels(self, dev, w, h, fmt, pix, buffer=None, copy_to_fb=False):
        """An image holding ``pix`` (file or ndarray contents) on the heap, in ``buffer`` or
        in the frame buffer."""
        self._w, self._h, self._fmt, self._fb = w, h, fmt, False
        nbytes = image_size(w, h, fmt)
        if copy_to_fb:
            fb = framebuffer(dev)
            if nbytes > len(fb.store):
                raise OSError(_fit_message(dev))
            fb.set(dev, w, h, fmt)
            self._store, self._fb = fb.store, True
        elif buffer is not None:
            if memoryview(buffer).nbytes < nbytes:
                raise ValueError("Buffer is too small")
            self._store = buffer
        else:
            dev.heap.alloc(nbytes, "image.Image", owner=self)
            self._store = bytearray(nbytes)
        _pixfmt.put_pixels(self, pix)
        dev.charge(dev.cost.image(w * h))

    @staticmethod
    def _wrap(store, w, h, fmt, in_fb):
        """An Image over ``store`` as it is (no allocation, no charge): what the methods that
        make an image (conversions, ``copy=True`` results, temporaries) call."""
        img = Image.__new__(Image)
        img._store, img._w, img._h, img._fmt, img._fb = store, w, h, fmt, in_fb
        return img

    @staticmethod
    def _arg_image(dev, obj):
        """``py_helper_arg_to_image`` (with ARG_IMAGE_ALLOC): an Image, or a path loaded into a
        temporary image."""
        if isinstance(obj, Image):
            return obj
        if isinstance(obj, str):
            w, h, fmt, pix = _imageio.read(dev, obj)
            tmp = Image._wrap(bytearray(image_size(w, h, fmt)), w, h, fmt, False)
            _pixfmt.put_pixels(tmp, pix)
            return tmp
        raise TypeError("Expected an image")

    @staticmethod
    def _is_image(obj):
        return isinstance(obj, Image)

    # format and memory ---------------------------------------------------
    def format(self):
        return self._fmt

    def size(self):
        if self._fmt == JPEG:
            return self._jpeg_len
        return image_size(self._w, self._h, self._fmt)

    def bytearray(self):
        """The pixel memory itself (no copy): a bytearray, or a memoryview over the first
        ``size()`` bytes when the storage is larger (frame buffer, shrunk in place)."""
        if len(self._store) == self.size() and isinstance(self._store, bytearray):
            return self._store
        return memoryview(self._store)[:self.size()]

    def __repr__(self):
        return '{"w":%d, "h":%d, "type":"%s", "size":%d}' % (
            self._w, self._h, _pixfmt.FORMAT_NAMES[self._fmt].lower(), self.size())

    # geometry ------------------------------------------------------------
    def width(self):
        return self._w

    def height(self):
        return self._h

    # the methods written in the _image_* modules are attached below (_METHODS); the
    # sequence protocol (_image_pixels) and the math operations (_image_lineop) are here
    __len__ = _image_pixels.length
    __iter__ = _image_pixels.iterate
    __getitem__ = _image_pixels.getitem
    __setitem__ = _image_pixels.setitem

    # conversions (_image_to) ---------------------------------------------
    def scale(self, *args, **kwargs):
        return _image_to.convert(self, None, False, args, kwargs)

    crop = scale

    def copy(self, *args, **kwargs):
        return _image_to.convert(self, None, True, args, kwargs)

    def to_grayscale(self, *args, **kwargs):
        return _image_to.convert(self, GRAYSCALE, False, args, kwargs)

    def to_rgb565(self, *args, **kwargs):
        return _image_to.convert(self, RGB565, False, args, kwargs)

    def to_bitmap(self, *args, **kwargs):
        return _image_to.convert(self, BINARY, False, args, kwargs)

    # math operations with another image, a path or a colour (_image_lineop)
    difference = _image_lineop.math_op("difference")
    add = _image_lineop.math_op("add")
    sub = _image_lineop.math_op("sub")
    rsub = _image_lineop.math_op("rsub")
    min = _image_lineop.math_op("min")
    max = _image_lineop.math_op("max")

    def negate(self):
        """``imlib_invert`` (4.5+) / ``imlib_negate`` (4.4): every bit of every pixel flipped,
        which for full-range channels is max - value."""
        dev = runtime.device()
        n = self.size()
        mv = np.frombuffer(self._store, np.uint8, n)
        mv ^= 0xFF                      # whole words, BINARY row padding included
        dev.charge(dev.cost.image(self._w * self._h))
        return self

    invert = negate

    # statistics (_histogram) ---------------------------------------------
    def get_histogram(self, *args, **kwargs):
        return _histogram_of(self, args, kwargs)

    histogram = get_histogram
    get_hist = get_histogram

    def get_statistics(self, *args, **kwargs):
        return _histogram_of(self, args, kwargs).get_statistics()

    statistics = get_statistics
    get_stats = get_statistics


def check_roi(img, roi):
    """``roi`` argument -> (x, y, w, h) clipped to ``img``, with OpenMV's ValueErrors."""
    return _args.clip_roi(img, roi)


# Image's methods written as functions of the image, by module: "name", or "alias=name" for a
# second name of the same method (py_image.c's locals table binds both to one function)
_METHODS = (
    (_image_pixels, "get_pixel set_pixel to_ndarray"),
    (_image_draw, "clear flush draw_line draw_rectangle draw_circle draw_ellipse draw_cross "
                  "draw_arrow draw_edges draw_keypoints"),
    (_image_lineop, "draw_image blend replace assign=replace set=replace"),
    (_image_filters, "mean median mode midpoint morph gaussian blur=gaussian "
                     "gaussian_blur=gaussian laplacian binary erode dilate open close "
                     "gamma_corr gamma=gamma_corr"),
    (_image_geometry, "lens_corr logpolar linpolar rotation_corr histeq mean_pooled"),
    (_image_encode, "to_jpeg compress=to_jpeg save"),
)


def _attach(cls, table):
    for module, names in table:
        for spec in names.split():
            alias, _, name = spec.rpartition("=")
            setattr(cls, alias or name, getattr(cls, name) if alias else getattr(module, name))


def _own_methods(cls):
    """Name the methods written in the private modules as if written here (``Image.mean``):
    Python's argument errors quote them (``Image.draw_edges() missing 1 required...``)."""
    for name, value in list(vars(cls).items()):
        if callable(value) and getattr(value, "__module__", __name__) != __name__ and \
                not value.__qualname__.startswith(cls.__name__ + "."):
            value.__name__, value.__qualname__ = name, "%s.%s" % (cls.__name__, name)


#: Image methods too light to gain from running untraced (a call or two each): every other
#: public method (and the constructor) is host-only work, run untraced under the line tracer
#: (``runtime.host_work``; none calls board code: docs/emulator.md "Speed")
_LIGHT = ("format", "size", "bytearray", "width", "height", "get_pixel", "set_pixel")


def _host_work_methods(cls, light):
    runtime.host_work_table(cls, " ".join(
        name for name, value in vars(cls).items() if isinstance(value, types.FunctionType)
        and (name == "__init__" or not name.startswith("_")) and name not in light))


_attach(Image, _METHODS)
_own_methods(Image)
_host_work_methods(Image, _LIGHT)
for _cls in (histogram, percentile_result, statistics_result):
    _cls.__module__ = __name__          # type(h) reads as before: image.histogram...
for _cls, _qual in ((Image, "image.Image"), (histogram, "image.histogram")):
    _surface.restrict_class(_cls, _qual)
