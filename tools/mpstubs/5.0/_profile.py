"""Facts of firmware profile 5.0 (OpenMV v5.0.0, board ARDUINO_NICLA_VISION) used by the stand-ins.
Must agree with host_emulator/profiles.py (tools/budget.py checks)."""
VERSION = (5, 0, 0)
ULAB_VERSION = "6.12.0-4D"
ULAB_MAX_DIMS = 4
SCALE_KWONLY = True
AUDIO_KWONLY = True
AUDIO_SAMPLES_KWARG = True
SPECTROGRAM_KWARGS = True
ML_LOAD_TO_FB = False       # Model(path, postprocess=None): no load_to_fb
