"""Training, export and reports for the TRACE Paw force and terrain models (`make train`).

Modules: :mod:`split` (time-block split), :mod:`metrics` (force errors in N and % of range),
:mod:`force` (the published fully connected network, its grid and the ridge baseline),
:mod:`terrain` (the nine published classifiers), :mod:`export` (TFLite, TFLM check, sidecars),
:mod:`calibrate` (per-unit fine-tuning) and :mod:`reports` (Markdown tables and plots).
The CLI is ``python -m tools.train {all,force,terrain,grid,calibrate,export}``.
"""
