"""``image.Image.to_jpeg`` (``compress`` on 4.4) and ``save``: the image as file bytes
(``_imageio``: Pillow's encoders, the format from the path's extension).

Functions of an image (``self``), attached to ``image.Image`` as its methods."""

from host_emulator import runtime
from host_emulator.openmv import _imageio
from host_emulator.openmv._args import clip_roi, kw_int, no_extra, openmv_tag, to_int
from host_emulator.openmv._pixfmt import JPEG, pixels_of


# compression -----------------------------------------------------------
def to_jpeg(self, *args, **kwargs):
    """``py_image_to(PIXFORMAT_JPEG)`` (v4.5+; ``compress`` on 4.4): the image becomes a
    JPEG in place (``copy=True``: a new image). The bytes come from Pillow's baseline
    encoder at the same quality, not from the firmware's ``jpeg_compress`` (listed in
    docs/fidelity.md); ``size()``, iteration and ``bytearray()`` give those bytes."""
    dev = runtime.device()
    if openmv_tag(dev) == "v4.4.2":
        quality = kw_int(args, 0, kwargs, "quality", 50)
        copy = False
    else:
        if args:
            raise TypeError("extra positional arguments given")
        allowed = ("x_scale", "y_scale", "roi", "rgb_channel", "alpha", "color_palette",
                   "alpha_palette", "hint", "copy", "copy_to_fb", "quality",
                   "encode_for_ide", "subsampling")
        for key in kwargs:
            if key not in allowed:
                raise TypeError("unexpected keyword argument '%s'" % key)
        other = [k for k in kwargs if k not in ("quality", "copy")]
        if other:
            raise NotImplementedError("image.Image.to_jpeg(%s=) is not emulated; see "
                                      "docs/fidelity.md" % other[0])
        quality = to_int(kwargs.get("quality", 90))
        copy = bool(kwargs.get("copy", False))
    if not 1 <= quality <= 100:
        raise ValueError("Quality must be between 1 and 100")
    if self._fmt == JPEG:
        return self
    data = _imageio.encode(pixels_of(self), self._fmt, "jpg", quality)
    dev.charge(dev.cost.image(self._w * self._h) * 4)
    if copy:
        out = self._wrap(bytearray(data), self._w, self._h, JPEG, False)
        out._jpeg_len = len(data)
        dev.heap.alloc(len(data), "image.Image", owner=out)
        return out
    room = len(self._store) if self._fb else self.size()
    if len(data) > room:
        raise MemoryError("Out of fast frame buffer stack memory")
    self._store[:len(data)] = data
    self._fmt, self._jpeg_len = JPEG, len(data)
    return self


# files ----------------------------------------------------------------
def save(self, path, *args, **kwargs):
    """``imlib_save_image``: format from the extension (``_imageio``); ``roi`` crops,
    ``quality`` (JPEG, default 50)."""
    dev = runtime.device()
    roi = kwargs.pop("roi", args[0] if args else None)
    quality = kwargs.pop("quality", args[1] if len(args) > 1 else 50)
    no_extra(kwargs)
    if not isinstance(path, str):
        raise TypeError("can't convert %s to str" % type(path).__name__)
    if self._fmt == JPEG:
        kind, target = _imageio.save_format(path, self._fmt)
        if kind == "bmp" and path.lower().endswith(".bmp"):
            raise OSError("Image is not BMP!")
        if kind != "jpg":
            raise NotImplementedError("image.Image.save of a JPEG image as %s is not "
                                      "emulated; see docs/fidelity.md" % kind)
        _imageio.write(dev, target if path.lower().endswith((".jpg", ".jpeg"))
                       else path + ".jpg", bytes(self._store[:self._jpeg_len]))
        return self
    x, y, w, h = clip_roi(self, roi)
    kind, target = _imageio.save_format(path, self._fmt)
    pix = pixels_of(self)[y:y + h, x:x + w]
    data = _imageio.encode(pix, self._fmt, kind, quality)
    _imageio.write(dev, target, data)
    dev.charge(dev.cost.image(w * h) + len(data) * dev.cost.byte_copy_us)
    return self
