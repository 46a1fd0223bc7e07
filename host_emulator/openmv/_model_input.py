"""The model-input path: the pixels TFLM's input callback draws from an image (``tf``/``ml``)."""

import numpy as np

from host_emulator import runtime
from host_emulator.openmv._pixfmt import (BILINEAR, BLACK_BACKGROUND, CENTER, GRAYSCALE, RGB565,
                                          SCALE_ASPECT_EXPAND, source_pixels)
from host_emulator.openmv._resample import draw


def model_input_pixels(img, roi, w, h, channels):
    """The bytes TFLM's input callback draws for an image (``py_tf_input_callback`` /
    ``ml.preprocessing.Normalization``): ``roi`` drawn into w x h with BILINEAR | CENTER |
    SCALE_ASPECT_EXPAND | BLACK_BACKGROUND (aspect kept, filled, overflow centre-cropped) in
    GRAYSCALE for 1 channel -> uint8 (h, w), or RGB565 for 3 channels, expanded to 8 bits ->
    uint8 (h, w, 3) (so colour inputs are quantized to 5/6/5 bits)."""
    if channels not in (1, 3):
        raise ValueError("Expected model input channels to be 1 or 3!")
    fmt = GRAYSCALE if channels == 1 else RGB565
    hint = BILINEAR | CENTER | SCALE_ASPECT_EXPAND | BLACK_BACKGROUND
    out = draw(source_pixels(img), img._fmt, roi, 1.0, 1.0, hint, w, h, fmt)
    dev = runtime.device()
    dev.charge(dev.cost.model_input(w * h))
    if channels == 1:
        return out
    p = out.astype(np.int32)
    r5, g6, b5 = (p >> 11) & 0x1F, (p >> 5) & 0x3F, p & 0x1F
    return np.stack([(r5 << 3) | (r5 >> 2), (g6 << 2) | (g6 >> 4), (b5 << 3) | (b5 >> 2)],
                    axis=-1).astype(np.uint8)
