"""Firmware profiles: the facts that differ between OpenMV releases on the Nicla Vision.

Every fact names its source in ``docs/fidelity.md`` (``file@tag``). Three profiles:

- ``4.4`` mirrors OpenMV v4.4.0-v4.4.2 (board NICLAV): ``tf`` module, flash FAT mounted at ``/``,
  183K GC heap, 512-byte USB CDC rings, audio callback and PCM buffer held only in C statics.
- ``4.6`` mirrors OpenMV v4.5.6-v4.7.x (board ARDUINO_NICLA_VISION, tag v4.6.20 read): ``ml``
  module whose image preprocessing leaves float tensors at raw 0..255, flash at ``/flash`` under
  a virtual root, split GC heap, audio roots registered.
- ``5.0`` mirrors OpenMV v5.0.x (tag v5.0.0, 2026-06-29): ``ml.Model(path)`` without
  ``load_to_fb`` (weights on the GC heap), one memory pool in place of frame buffer + fb_alloc,
  snapshot's wait loop runs scheduled callbacks, MicroPython 1.27, ulab 6.12.

v4.8.x is not a profile of its own: ``docs/fidelity.md`` ("v4.8") gives the argument why the
firmware's behaviour there is covered by ``4.6`` and ``5.0``.
"""


class Profile:
    """Immutable bundle of per-release facts; read by every emulated module."""

    def __init__(self, *shared, **facts):
        for part in shared:                 # facts several releases share, then its own
            self.__dict__.update(part)
        self.__dict__.update(facts)

    def __setattr__(self, name, value):
        raise AttributeError("profiles are read-only")

    def __repr__(self):
        return "Profile(%s, firmware %s)" % (self.name, self.version_string)


_COMMON = dict(
    cpu_mhz=400,                    # OMV_MAX_CPU_FREQ 400 / CPU_FREQ_HZ=400000000
    audio_samples=512,
    usb_debug_bauds=(921600, 12000000),   # line codings that put the 4.x USB_VCP in IDE mode
    usb_debug_mode="usbdbg",        # IDE_BAUDRATE_SLOW/FAST in usbd_cdc_interface.c (4.x)
    # set_pixformat/set_framesize/set_windowing re-pick the count: 3 when three frames fit, else
    # 2, else 1 (framebuffer_auto_adjust_buffers, framebuffer.c@v4.4.2;
    # omv_csi_set_framebuffers(-1), omv_csi.c@v4.6.20 / @v5.0.0). 4.4 gets 2 at HQVGA once ~100K
    # of models sit in fb_alloc.
    framebuffers_default=3,
    fb_bytes=400 * 1024,            # OMV_FB_SIZE
    audio_callback_protected=False, # mp_call_function_1 from a sched node, no nlr
)

#: Facts that hold from v4.5.6 (profile 4.6) through v5.0.0 (profile 5.0), each from the release
#: that brought it.
_SINCE_V456 = dict(
    fb_alloc_bytes=76 * 1024,           # 76K from v4.5.6 (5.0: the pool's fb_alloc share)
    has_tf=False,
    has_ml=True,
    arena_on_heap=True,                 # ml: arena on the GC heap, kept between calls
    ml_ndarray_ndim_strict=True,        # py_ml_process_input@v4.5.6..v5.0.0: ndim must equal
                                        # len(input_shape)
    ulab_max_dims=4,
    ulab_complex=False,
    ulab_spectrogram_kwargs=True,
    ulab_fft_numpy_compatible=True,     # 1 in 6.7.3 / 6.12's ulab.h; the Nicla keeps it
    ulab_scipy_special=False,
    audio_samples_kwarg=True,
    audio_kwonly=True,
    audio_gain_applied=True,
    audio_gc_roots=True,                # MP_REGISTER_ROOT_POINTER from v4.5.6 (6373e0d70)
    flash_mount="/flash",               # _boot.py: vfs.mount(fat, "/flash"); chdir
    sys_path=("", ".frozen", "/flash", "/flash/lib"),   # _boot.py@v4.6.20, @v5.0.0
    usb_cdc_ring=1024,
    scale_kwonly=True,
    scale_has_size=False,
    image_formats=("BINARY", "GRAYSCALE", "RGB565", "BAYER", "YUV422", "JPEG"),
    unsupported_ctrl="warn",            # printed warning from v4.5.0
    black_background_hint=True,
    image_errors_v44=False,
)

PROFILES = {
    "4.4": Profile(
        _COMMON,
        name="4.4",
        version=(4, 4, 2),
        version_string="4.4.2",
        mirrors="OpenMV v4.4.0-v4.4.2 (NICLAV board)",
        micropython=(1, 19, 0),         # py/mpconfig.h@887c1343 (lib v1.19-omv-r6; v4.4.0: -r1)
        heap_bytes=183 * 1024,          # OMV_HEAP_SIZE 183K, v4.3.3-v4.4.2
        heap_blocks=(183 * 1024,),
        fb_alloc_bytes=100 * 1024,      # OMV_FB_ALLOC_SIZE (<= v4.5.5)
        memory_pool_bytes=None,
        fb_alloc_error="Out of fast Frame Buffer Stack Memory! Please reduce the resolution of "
                       "the image you are running this algorithm on to bypass this issue!",
        fb_auto_buffers="half",         # framebuffer_auto_adjust_buffers (framebuffer.c)
        has_tf=True,                    # tf.load / classify / regression
        has_ml=False,
        arena_on_heap=False,            # tf: arena on the fb_alloc stack, re-made per call
        ml_load_to_fb=False,
        ml_image_normalised=True,       # tf classify: pixel / 255 for float inputs
        ml_ndarray_ndim_strict=False,
        ulab_version="5.1.1-2D-c",
        ulab_max_dims=2,
        ulab_complex=True,
        ulab_spectrogram_kwargs=False,  # scratchpad=/out=/log= arrive with ulab 6.7.3
        ulab_fft_numpy_compatible=False,    # ULAB_FFT_IS_NUMPY_COMPATIBLE: 0 in ulab 5.1.1's ulab.h
        ulab_scipy_special=True,
        audio_samples_kwarg=False,      # samples= arrives in v4.5.6
        audio_kwonly=False,             # keyword-only from v4.5.2
        audio_gain_applied=False,       # gain_db ignored by the 4.4 PDM path
        audio_gc_roots=False,           # g_pcmbuf / g_audio_callback: C statics (py_audio.c@v4.4.2)
        snapshot_runs_callbacks=False,  # bare WFI wait (sensor.c@v4.4.2)
        flash_mount="/",                # FatFS at the root, cwd "/"
        sys_path=("", ".frozen"),       # mp_init only: main.c@v4.4.2 adds no /lib
        usb_cdc_ring=512,               # MICROPY_HW_USB_CDC_{TX,RX}_DATA_SIZE (NICLAV)
        scale_kwonly=False,             # keyword-only from v4.5.5
        scale_has_size=True,            # x_size/y_size removed in v4.5.5
        image_formats=("BINARY", "GRAYSCALE", "RGB565"),
        unsupported_ctrl="raise",       # RuntimeError up to v4.4.3
        black_background_hint=False,
        image_errors_v44=True,
    ),
    "4.6": Profile(
        _COMMON, _SINCE_V456,
        name="4.6",
        version=(4, 6, 20),
        version_string="4.6.20",
        mirrors="OpenMV v4.5.6-v4.7.x (ARDUINO_NICLA_VISION board; tag v4.6.20 read)",
        micropython=(1, 24, 0),         # py/mpconfig.h@827c2b85 (v4.6.20; v4.5.6 has 1.23.0)
        heap_bytes=(32 + 63 + 276) * 1024,  # split GC heap from v4.5.6
        heap_blocks=(32 * 1024, 63 * 1024, 276 * 1024),
        memory_pool_bytes=None,
        fb_alloc_error="Out of fast frame buffer stack memory",     # fb_alloc.c
        fb_auto_buffers="fit",              # framebuffer_set_buffers(-1): up to 3 that fit
        ml_load_to_fb=True,
        ml_image_normalised=False,          # preprocessing.py rebinds a local: raw 0..255
        # code/ulab.c@20f7259a (modules/ulab, v4.6.0-v4.8.1; v4.5.6-9: 6.5.2)
        ulab_version="6.7.3-4D",
        snapshot_runs_callbacks=False,      # bare WFI wait (omv_csi.c@v4.6.20)
    ),
    "5.0": Profile(
        _COMMON, _SINCE_V456,
        name="5.0",
        version=(5, 0, 0),
        version_string="5.0.0",
        mirrors="OpenMV v5.0.x (ARDUINO_NICLA_VISION board; tag v5.0.0 read)",
        micropython=(1, 27, 0),
        heap_bytes=(30 + 63 + 276) * 1024,  # OMV_GC_BLOCK0..2_SIZE (board_config.h@v5.0.0)
        heap_blocks=(30 * 1024, 63 * 1024, 276 * 1024),
        # frame buffer (fb_bytes) and fb_alloc (fb_alloc_bytes) come out of one pool: their sum
        memory_pool_bytes=476 * 1024,       # OMV_UMA_BLOCK0_SIZE (TLSF, common/umalloc.c)
        fb_alloc_error="Out of memory",     # uma_fail(); there is no fb_alloc
        fb_auto_buffers="pool",             # framebuffer_resize: 3, 2 or 1 from the pool
        ml_load_to_fb=False,                # Model(path, postprocess=None): weights on the heap
        ml_image_normalised=True,           # fixed in eccb90699 (v4.8.0)
        ulab_version="6.12.0-4D",
        # mp_event_handle_nowait() in the wait (7f20081d9, v4.8.0+)
        snapshot_runs_callbacks=True,
        # no usbdbg on 5.0: 921600 is OMV_PROTOCOL_MAGIC_BAUDRATE (protocol/omv_protocol.h@v5.0.0),
        # which detaches USB_VCP from the REPL for the OpenMV protocol; 12,000,000 is a plain rate
        usb_debug_bauds=(921600,),
        usb_debug_mode="protocol",          # protocol/omv_protocol_channel_stmusb.c
    ),
}

NAMES = tuple(sorted(PROFILES))


def get(name):
    """Return the profile called ``name`` ('4.4', '4.6' or '5.0')."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError("unknown firmware profile %r; choose one of %s"
                         % (name, ", ".join(NAMES)))
