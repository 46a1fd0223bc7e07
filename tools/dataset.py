"""The TRACE Paw dataset on disk: writer, loader and validation (docs/dataset_format.md).

One directory holds one recording, from the virtual paw or from the rig::

    DIR/manifest.json   format, version, units, frame size, sample rate, unit seed, seed,
                        source, provenance, counts
    DIR/frames.csv      t_us,frame,fx,fy,fz,roll,pitch,yaw   (paw-frame N, degrees)
    DIR/frames/000000.png ...   lossless 8-bit gray 240x160
    DIR/clips.csv       clip,terrain[,extra columns]
    DIR/clips/<terrain>_0000.wav ...   16-bit mono 16 kHz PCM, 1 s, one footstep impact

Everything is plain: a spreadsheet opens the CSVs, any viewer the PNGs, any player the WAVs.
Loading checks all of it and raises :class:`DatasetError` naming the file, row and field.

The format and its reader are ``tools/dataset_read.py``, the writer ``tools/dataset_write.py``;
this module offers both under one name.
"""
from tools.dataset_read import (  # noqa: F401  (the format, its reader)
    FORMAT, FRAME_COLUMNS, FRAME_SIZE, MIN_CLIP_SAMPLES, OWNED, SAMPLE_RATE, SOURCES, TERRAINS,
    UNITS, VERSION, Dataset, DatasetError, load)
from tools.dataset_write import DatasetWriter, check_target  # noqa: F401  (its writer)
