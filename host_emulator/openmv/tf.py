"""OpenMV ``tf`` module (profile 4.4: firmware up to v4.5.5), running real TFLM.

Sources: ``openmv/openmv@v4.5.5:src/omv/modules/py_tf.c``,
``openmv/tensorflow-lib:libtf.cc``; memory: docs/fidelity.md.

- ``load(path, load_to_fb=False)``: the file is read onto the GC heap, or onto the fb_alloc stack
  (permanent, until ``free_from_fb()``) with ``load_to_fb``. TFLM is then given the whole free
  fb_alloc stack to measure the arena: ``ram()`` is arena used + 1024. TFLM failures (missing
  op, arena too small) raise OSError carrying TFLM's text.
- Every ``classify``/``regression`` allocates ``ram()`` bytes on the fb_alloc stack for the
  arena and frees it afterwards (MemoryError "Out of fast frame buffer stack memory"); a path
  instead of a model reloads the file onto the fb_alloc stack for that call.
- Image input: :func:`host_emulator.openmv.image.model_input_pixels`; float32 inputs get
  ``pixel * (1.0f/255.0f)``, int8 inputs ``pixel ^ 0x80``, uint8 the raw pixel.
- ``regression(model, data)`` as in v4.4.0-v4.4.2: ``data`` must be an ``array.array`` whose
  length equals ``input_width()``; its memory, read as float32 whatever the typecode (the C
  code casts the items to ``float *``, ``openmv/openmv:src/omv/modules/py_tf.c``
  ``py_tf_regression``), fills the input tensor in order (a ``[1, N]`` model
  has input_height 1 and input_width N, so ``array.array('f', N floats)`` is the way to feed the
  13-MFCC terrain model). Quantized inputs store ``int(x / scale + zero_point)`` truncated to 8
  bits (inferred, as in v4.5.3+).
- Outputs must be 1 x 1 x C; quantized outputs are dequantized as (q - zero_point) * scale.

In profile 4.6 the name ``tf`` is only an alias of the ``ml`` C module: ``tf.load`` and friends
raise AttributeError, ``tf.Model`` is ``ml.Model``.
"""

import array
import math
import os

import numpy as np

from host_emulator import runtime, tflm
from host_emulator.openmv import image
from host_emulator.openmv._model_file import read_model_file

_DTYPES = {np.dtype(np.uint8): "uint8", np.dtype(np.int8): "int8",
           np.dtype(np.float32): "float"}
_F255 = np.float32(1.0) / np.float32(255.0)


def __getattr__(name):
    dev = runtime.device()
    if dev.profile.has_tf and name in _PUBLIC:
        return _PUBLIC[name]
    if not dev.profile.has_tf and name == "Model":
        from host_emulator.openmv import ml
        return ml.Model
    raise AttributeError("'module' object has no attribute '%s'" % name)


def _hwc(shape, what):
    """libtf shape mapping; ``what`` is "Input" or "Output"."""
    if what == "Input":
        if len(shape) == 2:
            return shape[0], shape[1], 1
        if len(shape) == 3 and shape[2] in (1, 3):
            return shape
        if len(shape) == 4 and shape[0] == 1 and shape[3] in (1, 3):
            return shape[1:]
        raise OSError("Input dimensions should be [h][w](c=1), [h][w][c==1||c==3], or "
                      "[n==1][h][w][c==1||c==3]!")
    if len(shape) == 1:
        return 1, 1, shape[0]
    if len(shape) == 2 and shape[0] == 1:
        return 1, 1, shape[1]
    if len(shape) == 3:
        return shape
    if len(shape) == 4 and shape[0] == 1:
        return shape[1:]
    raise OSError("Output dimensions should be [c], [n==1][c], [h][w][c], or [n==1][h][w][c]!")


def _getters(attr, *names):
    """Methods of no argument returning ``self.<attr>[i]``, one for the i-th name (libtf's
    accessors of a shape or a result: ``input_height()`` is ``_in_hwc[0]``)."""
    def getter(index, name):
        def method(self):
            return getattr(self, attr)[index]
        method.__name__ = name
        return method
    return tuple(getter(i, name) for i, name in enumerate(names))


def _tensor_facts(side, *facts):
    """Methods of no argument returning a fact of the model's first input or output tensor
    (``side``: "inputs" or "outputs"; "datatype" is libtf's name of its dtype)."""
    def getter(fact):
        def method(self):
            info = getattr(self._tflm, side)[0]
            return _DTYPES[info.dtype] if fact == "datatype" else getattr(info, fact)
        method.__name__ = "%s_%s" % (side[:-1], fact)
        return method
    return tuple(getter(fact) for fact in facts)


class tf_classification:
    """One classify() result: rect(), x(), y(), w(), h(), output(); [0]..[4] index it."""

    def __init__(self, x, y, w, h, output):
        self._t = (x, y, w, h, output)

    def rect(self):
        return self._t[:4]

    x, y, w, h, output = _getters("_t", "x", "y", "w", "h", "output")

    def __getitem__(self, index):
        if isinstance(index, slice) and index.step not in (None, 1):
            raise NotImplementedError("only slices with step=1 (aka None) are supported")
        return self._t[index]

    def __len__(self):
        return 5

    def __repr__(self):
        return '{"x":%d, "y":%d, "w":%d, "h":%d, "output":%r}' % self._t


class tf_model:
    """A loaded model: ``len()``, ``ram()``, ``input_*()``/``output_*()`` are methods."""

    def __init__(self, data, name, load_to_fb=False, fb_stack=False):
        dev = runtime.device()
        self._data = data
        self._name = name
        if load_to_fb or fb_stack:
            self._fb_token = dev.fb.alloc(len(data), "tf model", permanent=load_to_fb)
        else:
            self._fb_token = None
            dev.heap.alloc(len(data), "tf model", owner=self)
        if load_to_fb:
            _fb_models().append(self._fb_token)
        try:
            free = dev.fb.capacity() - dev.fb.used()
            self._tflm = tflm.Model(data, arena_size=max(free, 0), name=name)
            self._in_hwc = _hwc(self._tflm.inputs[0].shape, "Input")
            self._out_hwc = _hwc(self._tflm.outputs[0].shape, "Output")
            for info in (self._tflm.inputs[0], self._tflm.outputs[0]):
                if info.dtype not in _DTYPES:
                    raise OSError("%s model data type should be 8-bit quantized!"
                                  % ("Input" if info is self._tflm.inputs[0] else "Output"))
        except tflm.TFLMError as exc:
            self._release(dev)
            raise OSError(str(exc) + "\nAllocateTensors() failed!") from None
        except OSError:
            self._release(dev)
            raise
        self._ram = self._tflm.arena_bytes + 1024
        tflm.record_arena(dev, name, self._tflm.arena_bytes)

    def _release(self, dev):
        if self._fb_token is not None:
            dev.fb.free(self._fb_token)
            if self._fb_token in _fb_models():
                _fb_models().remove(self._fb_token)

    # parameters ----------------------------------------------------------
    def len(self):
        return len(self._data)

    def ram(self):
        return self._ram

    input_height, input_width, input_channels = _getters(
        "_in_hwc", "input_height", "input_width", "input_channels")
    output_height, output_width, output_channels = _getters(
        "_out_hwc", "output_height", "output_width", "output_channels")
    input_datatype, input_scale, input_zero_point = _tensor_facts(
        "inputs", "datatype", "scale", "zero_point")
    output_datatype, output_scale, output_zero_point = _tensor_facts(
        "outputs", "datatype", "scale", "zero_point")

    def __repr__(self):
        return ('{"len":%d, "ram":%d, "input_height":%d, "input_width":%d, '
                '"input_channels":%d, "input_datatype":"%s", "input_scale":%f, '
                '"input_zero_point":%d, "output_height":%d, "output_width":%d, '
                '"output_channels":%d, "output_datatype":"%s", "output_scale":%f, '
                '"output_zero_point":%d}' % (
                    self.len(), self.ram(), self.input_height(), self.input_width(),
                    self.input_channels(), self.input_datatype(), self.input_scale(),
                    self.input_zero_point(), self.output_height(), self.output_width(),
                    self.output_channels(), self.output_datatype(), self.output_scale(),
                    self.output_zero_point()))

    # inference -----------------------------------------------------------
    def _run(self, tensor, invoke_error=None):
        """Arena on the fb_alloc stack for this call, invoke, dequantized output list."""
        if self._out_hwc[0] != 1:
            raise ValueError("Expected model output height to be 1!")
        if self._out_hwc[1] != 1:
            raise ValueError("Expected model output width to be 1!")
        dev = runtime.device()
        token = dev.fb.alloc(self._ram, "tf arena")
        try:
            out = self._tflm.invoke([tensor])[0]
        except tflm.TFLMError as exc:
            raise OSError(invoke_error or str(exc)) from None
        finally:
            dev.fb.free(token)
        dev.charge(dev.cost.tflm(self._tflm.macs))
        info = self._tflm.outputs[0]
        flat = out.reshape(-1)
        if info.dtype == np.float32:
            return [float(v) for v in flat]
        scale = np.float32(info.scale)
        return [float((np.float32(int(q) - info.zero_point)) * scale) for q in flat]

    def image_tensor(self, img, roi):
        """The input tensor the firmware builds from ``roi`` of ``img``."""
        h, w, c = self._in_hwc
        pix = image.model_input_pixels(img, roi, w, h, c)
        info = self._tflm.inputs[0]
        if info.dtype == np.float32:
            data = pix.astype(np.float32) * _F255
        elif info.dtype == np.int8:
            data = (pix ^ 0x80).view(np.int8)
        else:
            data = pix
        return data.reshape(info.shape)

    def classify(self, img, roi=None, min_scale=1.0, scale_mul=0.5, x_overlap=0, y_overlap=0):
        roi = image.check_roi(img, roi)
        min_scale, scale_mul = np.float32(min_scale), np.float32(scale_mul)
        x_overlap, y_overlap = np.float32(x_overlap), np.float32(y_overlap)
        if not 0 < min_scale <= 1:
            raise ValueError("0 < min_scale <= 1")
        if not 0 <= scale_mul < 1:
            raise ValueError("0 <= scale_mul < 1")
        if not (0 <= x_overlap < 1 or x_overlap == -1):
            raise ValueError("0 <= x_overlap < 1")
        if not (0 <= y_overlap < 1 or y_overlap == -1):
            raise ValueError("0 <= y_overlap < 1")
        rx, ry, rw, rh = roi
        results = []
        scale = np.float32(1.0)
        while scale >= min_scale:
            ww, wh = np.float32(rw) * scale, np.float32(rh) * scale
            for y in _steps(ry, rh, wh, y_overlap):
                for x in _steps(rx, rw, ww, x_overlap):
                    win = (x, y, int(ww), int(wh))
                    out = self._run(self.image_tensor(img, win))
                    results.append(tf_classification(x, y, int(ww), int(wh), out))
            scale = np.float32(scale * scale_mul)
        return results

    def regression(self, data):
        if not isinstance(data, array.array) or len(data) != self._in_hwc[1]:
            raise ValueError("Input array size is not same as model input size!")
        info = self._tflm.inputs[0]
        tensor = np.zeros(info.shape, info.dtype).reshape(-1)
        values = _as_float32_buffer(data)
        if info.dtype == np.float32:
            tensor[:len(values)] = values
        else:
            q = np.trunc(values / np.float32(info.scale) + info.zero_point).astype(np.int64)
            tensor[:len(values)] = (q & 0xFF).astype(np.uint8).view(info.dtype)
        return self._run(tensor.reshape(info.shape),
                         "Coundnt execute the model to predict the output")

    def segment(self, img, roi=None):
        raise NotImplementedError("emulator: tf segment() is not emulated")

    def detect(self, img, roi=None, thresholds=None, invert=False):
        raise NotImplementedError("emulator: tf detect() is not emulated")


def _as_float32_buffer(data):
    """The array's memory read as float32, as ``py_tf_regression`` does (``float *`` over the
    items, no typecode check): ``array('f')`` gives its values, ``array('i', [1])`` the float
    whose bits are 1. Arrays of 1- or 2-byte items make the board read past their end."""
    view = memoryview(data)     # board arrays hide .itemsize/.typecode as MicroPython does
    if view.itemsize != 4:
        raise NotImplementedError(
            "emulator: tf.regression reads array('%s') as float32 and runs past its %d bytes "
            "on the board; pass array('f')" % (view.format, view.nbytes))
    return np.frombuffer(view.tobytes(), "<f4").astype(np.float32)


def _steps(start, length, window, overlap):
    """Window origins of py_tf_classify along one axis (float32 maths, int truncation)."""
    length32 = np.float32(length)
    if overlap != -1:
        pos = int(start + math.fmod(length32, window) / np.float32(2))
    else:
        pos = int(start + (length32 - window) / np.float32(2))
    while pos + window <= start + length:
        yield pos
        step = window * (np.float32(1) - overlap) if overlap != -1 else length32
        pos = int(pos + step)


def _fb_models():
    return runtime.device().state.setdefault("tf_fb_models", [])


def _load(path, load_to_fb=False):
    dev = runtime.device()
    return tf_model(read_model_file(dev, path), os.path.basename(path), load_to_fb=load_to_fb)


def _load_builtin_model(name):
    raise OSError("emulator: built-in models (e.g. 'fomo_face_detection') are not emulated")


def _free_from_fb():
    dev = runtime.device()
    for token in reversed(_fb_models()):
        dev.fb.free(token)
    _fb_models().clear()


def _with_model(model_or_path, fn):
    if isinstance(model_or_path, tf_model):
        return fn(model_or_path)
    dev = runtime.device()
    model = tf_model(read_model_file(dev, model_or_path), os.path.basename(model_or_path),
                     fb_stack=True)
    try:
        return fn(model)
    finally:
        model._release(dev)


def _classify(model_or_path, img, **kwargs):
    return _with_model(model_or_path, lambda m: m.classify(img, **kwargs))


def _regression(model_or_path, data):
    return _with_model(model_or_path, lambda m: m.regression(data))


def _segment(model_or_path, img, **kwargs):
    return _with_model(model_or_path, lambda m: m.segment(img, **kwargs))


def _detect(model_or_path, img, **kwargs):
    return _with_model(model_or_path, lambda m: m.detect(img, **kwargs))


# host-only work, run untraced under the line tracer (runtime.host_work): loading a model,
# building its input and invoking it call no board code
runtime.host_work_table(tf_model, "__init__ classify regression")
runtime.host_work_table(globals(), "_load _classify _regression")

_PUBLIC = {"load": _load, "load_builtin_model": _load_builtin_model,
           "free_from_fb": _free_from_fb, "classify": _classify, "regression": _regression,
           "segment": _segment, "detect": _detect, "tf_model": tf_model,
           "tf_classification": tf_classification}
