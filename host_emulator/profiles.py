"""Firmware profiles: the facts that differ between OpenMV generations on the Nicla Vision.

Sources are in ``../shared/research/openmv_api.md`` (section 0, the version map, and section 7,
memory). Profile ``4.4`` mirrors OpenMV v4.4.0-v4.4.2 (the 183K GC heap of
``src/omv/boards/NICLAV/omv_boardconfig.h``, the ``tf`` module, ulab 5.x/6.0 with at most two
dimensions, 512 samples per scheduled audio callback from v4.4.2). Profile ``4.6`` mirrors
OpenMV v4.6.x (``ml.Model``, ``tf.load`` gone, keyword-only ``Image.scale`` without
``x_size``, ulab 6.7.3 with four dimensions and no complex, TFLM arena on the GC heap).
"""


class Profile:
    """Immutable bundle of per-generation facts; read by every emulated module."""

    def __init__(self, **facts):
        self.__dict__.update(facts)

    def __setattr__(self, name, value):
        raise AttributeError("profiles are read-only")

    def __repr__(self):
        return "Profile(%s, firmware %s)" % (self.name, self.version_string)


PROFILES = {
    "4.4": Profile(
        name="4.4",
        version=(4, 4, 2),
        version_string="4.4.2",
        mirrors="OpenMV v4.4.0-v4.4.2 (NICLAV board)",
        heap_bytes=183 * 1024,          # OMV_HEAP_SIZE 183K, v4.3.3-v4.4.2
        fb_bytes=400 * 1024,            # OMV_FB_SIZE
        fb_alloc_bytes=100 * 1024,      # OMV_FB_ALLOC_SIZE (<= v4.5.5)
        has_tf=True,                    # tf.load / classify / regression
        has_ml=False,
        arena_on_heap=False,            # tf: arena on the fb_alloc stack, re-made per call
        ulab_version="6.0.12-2D-c",
        ulab_max_dims=2,
        ulab_complex=True,
        ulab_spectrogram_kwargs=False,  # scratchpad=/out=/log= arrive with ulab 6.7.3
        audio_samples=512,
        audio_samples_kwarg=False,      # samples= arrives in v4.5.6
        audio_kwonly=False,             # keyword-only from v4.5.2
        scale_kwonly=False,             # keyword-only from v4.5.5
        scale_has_size=True,            # x_size/y_size removed in v4.5.5
        image_formats=("BINARY", "GRAYSCALE", "RGB565"),
        unsupported_ctrl="raise",       # RuntimeError up to v4.4.3
    ),
    "4.6": Profile(
        name="4.6",
        version=(4, 6, 0),
        version_string="4.6.0",
        mirrors="OpenMV v4.6.x (ARDUINO_NICLA_VISION board)",
        heap_bytes=(32 + 63 + 276) * 1024,  # split GC heap from v4.5.6
        fb_bytes=400 * 1024,
        fb_alloc_bytes=76 * 1024,           # 76K from v4.5.6
        has_tf=False,
        has_ml=True,
        arena_on_heap=True,                 # ml: arena on the GC heap, kept between calls
        ulab_version="6.7.3-4D",
        ulab_max_dims=4,
        ulab_complex=False,
        ulab_spectrogram_kwargs=True,
        audio_samples=512,
        audio_samples_kwarg=True,
        audio_kwonly=True,
        scale_kwonly=True,
        scale_has_size=False,
        image_formats=("BINARY", "GRAYSCALE", "RGB565", "BAYER", "YUV422", "JPEG"),
        unsupported_ctrl="warn",            # printed warning from v4.5.0
    ),
}


def get(name):
    """Return the profile called ``name`` ('4.4' or '4.6')."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError("unknown firmware profile %r; choose one of %s"
                         % (name, ", ".join(sorted(PROFILES))))
