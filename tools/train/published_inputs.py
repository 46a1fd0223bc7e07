"""The published pipeline's force inputs, for the calibration's Table I (``make calibration``).

Facts of ntnu-arl/trace_paw@667beef (its data collection and training; the files named):

- On the camera (``SmartPawDataset/sensors/NiclaVision/device_code/image/main.py``): HQVGA
  240x160 grayscale, ``img.scale(x_size=45, y_size=30)`` without a hint (nearest), the raw
  45x30 bytes sent to the host (``rpc_image_transfer.py`` reshapes them to (30, 45)).
- On the host (``SmartPawDataset/utils.py`` ``saveImage``): ``cv2.imwrite(...'.jpeg', image)``,
  OpenCV's default JPEG quality 95. Every frame of the dataset is that 45x30 JPEG.
- In training (``NeuralNetwork/forceEstimation.ipynb`` cell 6, ``decodeImage``):
  ``tf.image.decode_jpeg(channels=1, dct_method='INTEGER_ACCURATE')``,
  ``convert_image_dtype`` to float in [0, 1], then ``tf.image.resize([IMG_H, IMG_W],
  method='bicubic')``. With IMG_H, IMG_W = 30, 45 (cell 5) that is the identity; the two
  60x90 structures of Table I (saved as ``saved_model/machined_Model_60x90_3Layers_4_*``:
  InputLayer (None, 60, 90, 1), no Resizing layer) were therefore fed the same 45x30 JPEGs
  upsampled by bicubic interpolation: no more detail than 30x45, twice the pixels per axis.

:func:`published` is that path from the firmware's nearest 45x30 inputs (which are the
camera's ``img.scale``, ``tools/features.py``): the JPEG by OpenCV (``cv2.imencode``, quality
95 as ``imwrite``'s default), decoded and resized by TensorFlow exactly as cell 6.
"""
import numpy as np

QUALITY = 95                    # cv2.imwrite's default IMWRITE_JPEG_QUALITY
STORED = (30, 45)               # what the published camera sent and the host stored


def jpeg(x, quality=QUALITY):
    """``x`` (N, H, W, 1) float in [0, 1] (pixel / 255) through a grayscale JPEG of
    ``quality`` written by OpenCV and read back by TensorFlow (INTEGER_ACCURATE IDCT), as
    float32 in [0, 1]."""
    import cv2
    import tensorflow as tf
    x = np.asarray(x)
    if x.ndim != 4 or x.shape[-1] != 1:
        raise ValueError("jpeg: expected (N, H, W, 1) inputs, got %s" % (x.shape,))
    u8 = np.rint(np.clip(x[..., 0], 0.0, 1.0) * 255.0).astype(np.uint8)
    out = np.empty(x.shape, np.float32)
    for i, img in enumerate(u8):
        ok, buf = cv2.imencode(".jpeg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:
            raise ValueError("jpeg: OpenCV could not encode frame %d" % i)
        dec = tf.image.decode_jpeg(buf.tobytes(), channels=1, dct_method="INTEGER_ACCURATE")
        out[i] = dec.numpy().astype(np.float32) / np.float32(255.0)
    return out


def resize(x, size, method="bicubic"):
    """``tf.image.resize(x, size, method)`` (the notebook's, no antialias) as float32; the
    identity when ``size`` is the inputs' own."""
    import tensorflow as tf
    x = np.asarray(x, np.float32)
    if tuple(size) == tuple(x.shape[1:3]):
        return x
    out = [tf.image.resize(x[i:i + 2048], list(size), method=method).numpy()
           for i in range(0, len(x), 2048)]
    return np.concatenate(out).astype(np.float32)


def published(x, size, quality=QUALITY, method="bicubic"):
    """The published input of a structure of input ``size`` from the firmware's nearest
    45x30 inputs ``x`` (N, 30, 45, 1): JPEG of ``quality`` (None: none), then ``method``
    to ``size``."""
    x = np.asarray(x, np.float32)
    if tuple(x.shape[1:3]) != STORED:
        raise ValueError("published inputs: expected the stored 30x45 inputs, got %s"
                         % (x.shape[1:3],))
    if quality is not None:
        x = jpeg(x, quality)
    return resize(x, size, method)
