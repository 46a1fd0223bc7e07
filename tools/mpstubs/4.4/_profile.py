"""Facts of firmware profile 4.4 (OpenMV v4.4.2, board NICLAV) used by the stand-ins.
Must agree with host_emulator/profiles.py (tools/budget.py checks)."""
VERSION = (4, 4, 2)
ULAB_VERSION = "5.1.1-2D-c"
ULAB_MAX_DIMS = 2
SCALE_KWONLY = False        # Image.scale: positional + x_size/y_size until v4.5.4
AUDIO_KWONLY = False        # audio.init: keyword-only from v4.5.2
AUDIO_SAMPLES_KWARG = False # samples= from v4.5.6
SPECTROGRAM_KWARGS = False  # scratchpad=/out=/log= from ulab 6.7.3
ML_LOAD_TO_FB = False       # no ml module
