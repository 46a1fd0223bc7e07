# TRACE Paw: every target bootstraps its own virtual environment from the pinned requirements.
PY        ?= python3
VENV      := .venv
VPY       := $(VENV)/bin/python
TVENV     := .venv-train
TPY       := $(TVENV)/bin/python
FIRMWARE  ?= 4.4
SECONDS   ?= 20
PORT      ?=
MPY       ?= 0
DATA      ?= data/virtual
# the terrain model's dataset: each terrain's clips under the calibrated acoustics, then the
# default ones (tools/virtual_paw/generate.py; docs/calibration.md "The walk on the calibrated
# paw"); 200 frames, which the terrain training does not read
TDATA     ?= data/virtual-terrain
TACOUSTICS := paper+default
COSTS     ?= central
OPENMV    ?=

.PHONY: emulate test test-core test-train bench budget data train train-tile-flow grid deploy preview clean mutate examples figures lint

$(VENV)/.installed: requirements/emulator.txt requirements/pawlink.txt
	$(PY) -m venv $(VENV)
	$(VPY) -m pip install -q --upgrade pip
	$(VPY) -m pip install -q -r requirements/emulator.txt
	touch $@

$(TVENV)/.installed: requirements/train.txt requirements/emulator.txt requirements/pawlink.txt
	$(PY) -m venv $(TVENV)
	$(TPY) -m pip install -q --upgrade pip
	$(TPY) -m pip install -q -r requirements/train.txt
	touch $@

$(VENV)/.mutate-installed: requirements/mutate.txt $(VENV)/.installed
	$(VPY) -m pip install -q -r requirements/mutate.txt
	touch $@

emulate: $(VENV)/.installed
	$(VPY) -m tools.emulate --firmware $(FIRMWARE) --seconds $(SECONDS) --costs $(COSTS)

test: test-core test-train

test-core: $(VENV)/.installed
	$(VPY) -m pytest -q -m "not train" tests

test-train: $(TVENV)/.installed
	$(TPY) -m pytest -q -m train tests

# ruff, configured in pyproject.toml ([tool.ruff])
lint: $(VENV)/.installed
	$(VPY) -m ruff check board host_emulator tools tests

# mutation score (docs/testing.md): hours for everything; FILES=board/lib/terrain.py,... for a part
mutate: $(VENV)/.mutate-installed
	$(VPY) tests/mutate.py $(if $(FILES),--files $(FILES),)

bench: $(VENV)/.installed
	$(VPY) -m tools.bench

budget: $(VENV)/.installed
	$(VPY) -m tools.budget

data: $(VENV)/.installed
	$(VPY) -m tools.virtual_paw dataset --out $(DATA)

# the shipped models: the tile-flow force network (models/force.*: transfers between paws; 96
# virtual units and 32 of small lattice pitch, --pitch-units: reports/transfer.md "Per-paw
# transfer"; tools/train/tile_flow_run.py), the pixel force network (models/pixels, a model
# for one paw: the lowest error on its own unit) from DATA, the terrain network from TDATA (both
# acoustics; made if absent, used as it is if present: TDATA=data/mypaw for a real paw's
# clips). reports/training.md, rewritten whole by each
# run, carries reports/tile_flow.md and each section's dataset and command (reports/metrics.json)
train: $(TVENV)/.installed
	$(MAKE) train-tile-flow
	$(TPY) -m tools.train force --data $(DATA) --generate --models build/train/models --reports reports
	test -d $(TDATA) || $(VPY) -m tools.virtual_paw dataset --out $(TDATA) --frames 200 \
		--acoustics $(TACOUSTICS)
	$(TPY) -m tools.train terrain --data $(TDATA) --models build/train/models --reports reports
	mkdir -p models/pixels
	cp build/train/models/terrain.json build/train/models/terrain.tflite models/
	cp build/train/models/force.json build/train/models/force.tflite models/pixels/

# the tile-flow force model alone (6-10 min): models/force.* + force_replay.npz,
# reports/tile_flow.md, then the model's standing bias for the gain command (models/force_gain.json)
train-tile-flow: $(TVENV)/.installed
	$(TPY) -m tools.train tile-flow --models models --reports reports --pitch-units 32:10.3-11.2
	$(TPY) -m tools.train gain --bias 0-19,28-31 --model models/force.tflite

grid: $(TVENV)/.installed
	$(TPY) -m tools.train grid --data $(DATA) --generate --reports reports

# issue 14: the virtual paw against the paper (published protocol: random frame split, Table II
# as the published notebook takes it over 5 random splits; the calibrated acoustics, CALAUDIO:
# docs/calibration.md), table in reports/calibration.md; the training run itself goes to
# build/calibration (shipped models untouched). A dataset made with other acoustics, another
# camera or another rig is replaced (tools/virtual_paw/provenance.py).
.PHONY: calibration calibration-table calibrate-paw gain-paw calibration-terrain
CALIB     := build/calibration
PAW       ?=
FRAMES    ?= 400
CALDATA   ?= data/virtual-calibrated
# the acoustics of tools/virtual_paw/microphone.py CALIBRATED (spread, recording patches)
CALAUDIO  := --acoustics paper
CALSPLITS := --terrain-splits 5
# the force half: the sensor gain fitted to the paper's force figures (camera paper-rig: fitted
# with the rig's labels below; paper: the one fitted with true labels), and the published
# notebook's training recipe (Table I's other structures capped at 300 of its 1,000 epochs)
CALCAM    ?= paper-rig
CALRECIPE := --recipe paper
T1EPOCHS  := 300
# the labels as the published rig records them (its per-frame pose error: a yaw error, fitted;
# tools/virtual_paw/rig.py); CALRIG=default: the true force
CALRIG    ?= paper
# Table I's input path: published = the published pipeline's (the camera's nearest 45x30, JPEG
# quality 95, bicubic to each structure's size: tools/train/published_inputs.py), trained by
# tools/train/table_i_inputs.py after the run; firmware = each size resized nearest from the
# frame, inside the run (as before 17 December)
TABLE1    ?= published
calibration: $(TVENV)/.installed
	$(VPY) -m tools.virtual_paw.provenance $(CALDATA) acoustics=paper camera=$(CALCAM) \
		rig=$(CALRIG) \
		|| $(VPY) -m tools.virtual_paw dataset --out $(CALDATA) $(CALAUDIO) --camera $(CALCAM) \
		--rig $(CALRIG) --force
	$(TPY) -m tools.train all --data $(CALDATA) --split paper $(CALRECIPE) --other-unit-frames 0 \
		--table1-epochs $(if $(filter published,$(TABLE1)),0,$(T1EPOCHS)) \
		--no-int8 $(CALSPLITS) --models $(CALIB)/models --reports $(CALIB)/reports
	$(if $(filter published,$(TABLE1)),$(TPY) -m tools.train.table_i_inputs --data $(CALDATA) \
		--metrics $(CALIB)/reports/metrics.json --inputs published --epochs $(T1EPOCHS),)
	$(MAKE) calibration-table

# the Table II half alone (a few minutes): the same clips (their random streams are the clips'
# own, docs/calibration.md) with 200 frames; metrics in build/calibration-terrain/reports
calibration-terrain: $(TVENV)/.installed
	mkdir -p build/calibration-terrain
	test -d build/calibration-terrain/data \
		&& grep -q '"acoustics": "paper"' build/calibration-terrain/data/manifest.json \
		|| $(VPY) -m tools.virtual_paw dataset --out build/calibration-terrain/data --frames 200 \
		$(CALAUDIO) --force
	$(TPY) -m tools.train terrain --data build/calibration-terrain/data --split paper \
		$(CALSPLITS) --models build/calibration-terrain/models \
		--reports build/calibration-terrain/reports

calibration-table: $(VENV)/.installed
	$(VPY) -m tools.train calibration-table --before reports/calibration_before.json \
		--metrics $(CALIB)/reports/metrics.json --out reports/calibration.md

# a new paw: fine-tune the shipped force model on its first FRAMES frames (PAW=data/mypaw)
calibrate-paw: $(TVENV)/.installed
	$(TPY) -m tools.train calibrate --model models/force.tflite --data $(PAW) --frames $(FRAMES) \
		--out models/$(notdir $(PAW))

# a new paw, no labelled frame: one force gain from a pawlink CSV of it standing still
# (STAND=stand.csv, FZ=the foot's known vertical load in N) -> models/<name of STAND>
gain-paw: $(VENV)/.installed
	$(VPY) -m tools.train gain --model models/force.tflite --csv $(STAND) --fz $(FZ) \
		--out models/$(basename $(notdir $(STAND)))

preview: $(VENV)/.installed
	$(VPY) -m tools.virtual_paw preview --out reports/virtual_paw_preview.png

# the README's figures (tracked): everyday commands write theirs under build/ instead
figures: $(VENV)/.installed
	$(VPY) -m tools.emulate --firmware 4.4 --seconds 20 --no-live --png reports/emulate.png
	$(VPY) -m tools.virtual_paw preview --out reports/virtual_paw_preview.png

deploy: $(VENV)/.installed
	$(VPY) -m tools.deploy --port "$(PORT)" $(if $(filter 1,$(MPY)),--mpy,)

clean:
	rm -rf $(VENV) $(TVENV) .pytest_cache build

# OpenMV's own example scripts on the emulator, per profile (docs/fidelity.md, "OpenMV example
# scripts"): make examples OPENMV=/path/to/openmv/openmv [MARKDOWN=1]
examples: $(VENV)/.installed
	$(VPY) -m tools.openmv_examples $(if $(OPENMV),--openmv "$(OPENMV)",) $(if $(filter 1,$(MARKDOWN)),--markdown,)
