"""Stand-in for OpenMV v4.4.2's ``tf`` module (``py_tf.c``; ``openmv_api.md`` section 4a).

Placement: a model is read onto the GC heap by ``load(path)`` and kept off it with
``load_to_fb=True``; the tensor arena is on the fb_alloc stack, made per call, so nothing of it
is on the heap. Results are Python lists and ``tf_classification`` objects on the heap, as in
the firmware. Inference values are stand-ins (``_model``).
"""
import array
import _model


def _getters(attr, n):
    """n methods of no argument, the i-th returning ``self.<attr>[i]`` (libtf's accessors)."""
    def getter(index):
        def method(self):
            return getattr(self, attr)[index]
        return method
    return tuple(getter(i) for i in range(n))


class tf_classification:
    def __init__(self, rect, output):
        self._rect = rect
        self._output = output

    def rect(self):
        return self._rect

    x, y, w, h = _getters("_rect", 4)

    def output(self):
        return self._output

    def __getitem__(self, i):
        return (self._rect + (self._output,))[i]


class tf_model:
    def __init__(self, path, load_to_fb):
        self._facts = _model.Facts(path)
        self._data = None if load_to_fb else _model.read_model(path)
        shape = self._facts.input_shape
        if len(shape) == 2:
            self._hwc = (shape[0], shape[1], 1)
        else:
            self._hwc = shape[-3:]
        if shape[0] != 1 and len(shape) == 4:
            raise OSError("Expected batch size 1")
        out = self._facts.output_shape      # libtf's output mapping (py_tf.c@v4.4.2)
        if len(out) == 1 or (len(out) == 2 and out[0] == 1):
            self._out_hwc = (1, 1, out[-1])
        else:
            self._out_hwc = tuple(out[-3:])

    def len(self):
        return self._facts.len

    def ram(self):
        return self._facts.arena + 1024

    input_height, input_width, input_channels = _getters("_hwc", 3)
    output_height, output_width, output_channels = _getters("_out_hwc", 3)

    def input_datatype(self):
        return "float"

    def output_datatype(self):
        return "float"

    def classify(self, img, roi=None, min_scale=1.0, scale_mul=0.5, x_overlap=0, y_overlap=0):
        if not 0 < min_scale <= 1:
            raise ValueError("0 < min_scale <= 1")
        rect = roi or (0, 0, img.width(), img.height())
        out = _model.outputs(self._facts.n_out, [0.0] * self._facts.n_out)
        return [tf_classification(tuple(rect), out)]

    def regression(self, data):
        if not isinstance(data, array.array) or len(data) != self._hwc[1]:
            raise ValueError("Input array size is not same as model input size!")
        return _model.outputs(self._facts.n_out, [0.0] * self._facts.n_out)


def load(path, load_to_fb=False):
    return tf_model(path, load_to_fb)


def _model_of(path_or_model):
    return path_or_model if isinstance(path_or_model, tf_model) else tf_model(path_or_model, True)


def classify(path_or_model, img, **kw):
    return _model_of(path_or_model).classify(img, **kw)


def regression(path_or_model, data):
    return _model_of(path_or_model).regression(data)


def free_from_fb():
    pass
