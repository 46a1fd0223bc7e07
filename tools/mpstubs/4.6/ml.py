"""Stand-in for OpenMV v4.6's ``ml.Model`` (``py_ml.c``; ``openmv_api.md`` section 4b).

Placement: the tensor arena (``ram`` = arena + 1024 bytes) is allocated on the GC heap when the
model is made and kept; the model data is read onto the heap unless ``load_to_fb=True``.
``predict`` checks its inputs as the firmware does and returns a list of new float ndarrays
with the output shapes. Inference values are stand-ins (``_model``).
"""
import _model
import image
from ulab import numpy as np


class Model:
    def __init__(self, path, load_to_fb=False):
        facts = _model.Facts(path)
        self._facts = facts
        self._data = None if load_to_fb else _model.read_model(path)
        self._arena = bytearray(facts.arena + 1024)
        self.len = facts.len
        self.ram = facts.arena + 1024
        self.input_shape = (facts.input_shape,)
        self.input_dtype = ("f",)
        self.input_scale = (1.0,)
        self.input_zero_point = (0,)
        self.output_shape = (facts.output_shape,)
        self.output_dtype = ("f",)
        self.output_scale = (1.0,)
        self.output_zero_point = (0,)
        self.labels = None

    def predict(self, inputs, callback=None):
        if not isinstance(inputs, list):
            raise ValueError("Unsupported input type. Expected a list")
        for x in inputs:
            if isinstance(x, np.ndarray):
                if x.shape != self._facts.input_shape:
                    raise ValueError("Input shape does not match the model input shape")
            elif not isinstance(x, image.Image) and not callable(x):
                raise ValueError("Unsupported input type")
        out = np.zeros(self._facts.output_shape)
        _model.outputs(self._facts.n_out, out.reshape((self._facts.n_out,)))
        outputs = [out]
        if callback is not None:
            return callback(self, inputs, outputs)
        return outputs
