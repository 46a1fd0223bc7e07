"""Facts of firmware profile 4.6 (OpenMV v4.6.20, board ARDUINO_NICLA_VISION) used by the stand-ins.
Must agree with host_emulator/profiles.py (tools/budget.py checks)."""
VERSION = (4, 6, 20)
ULAB_VERSION = "6.7.3-4D"
ULAB_MAX_DIMS = 4
SCALE_KWONLY = True
AUDIO_KWONLY = True
AUDIO_SAMPLES_KWARG = True
SPECTROGRAM_KWARGS = True
ML_LOAD_TO_FB = True        # Model(path, load_to_fb=False)
