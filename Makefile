# The README's commands. Everything installs itself into .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

NOTEBOOKS := $(wildcard notebooks/[0-9]*.ipynb)
EXECUTED  := $(patsubst notebooks/%.ipynb,build/notebooks/%.ipynb,$(NOTEBOOKS))
SOURCES   := $(wildcard biflag/*.py biflag/*/*.py)

.PHONY: test test-browser bench-browser paper bench bench-training train sweep sweep-shipped sweep-timing sweep-rewards sweep-noise sweep-noise-averaged study-noise study-representatives pending-noise sweep-steering pending-steering lab strip clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

## make test: the whole test suite
test: $(STAMP)
	$(BIN)/python -m pytest

## make paper: run every notebook (one target each, so make -j2 works) from data/; never retrains
paper: $(EXECUTED) REPRODUCTION.md

## REPRODUCTION.md shows the notebooks' figures: it copies their PNGs into docs/figures/
REPRODUCTION.md: $(EXECUTED) $(SOURCES) $(wildcard data/index.csv data/*/index.csv data/sweep_timing.json) $(STAMP)
	$(BIN)/python -m biflag.figures.reproduction

build/notebooks/%.ipynb: notebooks/%.ipynb $(SOURCES) $(wildcard data/index.csv data/*/index.csv) $(STAMP)
	@mkdir -p $(@D)
	PATH="$(abspath $(BIN)):$$PATH" MPLBACKEND=agg $(BIN)/papermill --cwd notebooks --log-level WARNING -p explore False $< $@

## make test-browser: the explorers in JupyterLab in headless Chromium (needs Debian's chromium, chromium-driver);
## it asserts what must always hold (complete pictures, every control moves, a new picture after every move), no time
test-browser: $(STAMP)
	BIFLAG_BROWSER=1 $(BIN)/python -m pytest tests/test_browser.py -s

## make bench-browser: the same probe; its latencies (median, maximum per explorer, the flow viewer's frames per
## second, against the goal: median < 0.1 s, maximum < 0.2 s) printed and kept in build/bench_browser.json
bench-browser: $(STAMP)
	@mkdir -p build
	BIFLAG_BROWSER=1 BIFLAG_BROWSER_RECORD=build/bench_browser.json $(BIN)/python -m pytest tests/test_browser.py -s -q

## make lab: JupyterLab on the notebooks, from the project's environment (--allow-root only for root)
lab: $(STAMP)
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/jupyter lab --ServerApp.root_dir=notebooks \
	  $(if $(filter 0,$(shell id -u)),--allow-root)

## make strip: remove outputs and papermill metadata from the notebook sources
strip: $(STAMP)
	$(BIN)/nbstripout --extra-keys "metadata.papermill cell.metadata.papermill" $(NOTEBOOKS)

## make bench: in under a minute, the compiled kernel (with and without noise) vs the plain reference, and one
## generation's evaluation
bench: $(STAMP)
	$(BIN)/python -m biflag.bench

## make bench-training: whole training runs (fast, neat-python's own code, under noise), split per generation into
## the evaluation and the rest (about 15-20 minutes)
bench-training: $(STAMP)
	$(BIN)/python -m biflag.bench --training

## make train / make sweep: retrain from scratch (hours for the full sweep)
train: $(STAMP)
	$(BIN)/biflag train --rb 6 --mode S --seed 0 --out runs --resume

sweep: $(STAMP)
	$(BIN)/biflag sweep --rb 3 4 5 6 7 8 --mode S N --seeds 20 --out runs

## make sweep-shipped: the sweep, then ship it into data/ (what data/ holds)
sweep-shipped: sweep
	$(BIN)/python -m biflag.data.results runs

## make sweep-timing: time a tenth of the sweep (seeds 0 and 1 everywhere) from scratch, into data/sweep_timing.json
sweep-timing: $(STAMP)
	rm -rf runs/timing
	$(BIN)/biflag sweep --rb 3 4 5 6 7 8 --mode S N --seeds 2 --out runs/timing --record data/sweep_timing.json

## make sweep-rewards: the runs of notebook 09 into runs/rewards: for the strokes' efficiency; for speed under a
## bound on the strokes' dipole, each bound beside the first runs' bound on the window's plain mean (speed-dipole);
## last the first runs for the window's plain efficiency (efficiency). The notebook shows how the first runs were
## won by the start's transient and the window's cut.
## (SWEEP_ARGS="--scheduler tcp://HOST:8786" sends them to a running Dask cluster)
## The bounds start below the unconstrained pusher's p_bar (+5.2 at R_b 5, +3.8 at 8): a bound above it does not
## bind, and its runs are the paper's speed-trained ones, which the front shows as its unconstrained end.
DIPOLE_BOUNDS := 3 1.5 0 -1 -2
sweep-rewards: $(STAMP)
	$(BIN)/biflag sweep --rb 5 3 4 6 7 8 --mode S --seeds 10 --reward stroke-efficiency --out runs/rewards $(SWEEP_ARGS)
	$(BIN)/biflag sweep --rb 5 --mode N --seeds 10 --reward stroke-efficiency --out runs/rewards $(SWEEP_ARGS)
	for x in $(DIPOLE_BOUNDS); do for reward in speed-stroke-dipole speed-dipole; do \
	  $(BIN)/biflag sweep --rb 5 8 --mode S --seeds 5 --reward $$reward --dipole-max $$x --out runs/rewards \
	  $(SWEEP_ARGS) || exit 1; done; done
	$(BIN)/biflag sweep --rb 5 3 4 6 --mode S --seeds 10 --reward efficiency --out runs/rewards $(SWEEP_ARGS)

## make sweep-noise: the runs of notebook 08 (trained under thermal noise), into runs/noise.
## kT / (f_max R_f) per body size, from the noise-free policies' losses (notebook 08's robustness table): >= 30 %
## (their beads collide), ~10 % (7 % at R_b 5 at 0.003; at R_b 8 the loss rises from 4 % at 0.0013 to 28 % at
## 0.003, hence 0.002 there), room temperature. S at R_b 8 was also trained at 0.003, before that table existed.
NOISE_LEVELS_5 := 0.01 0.003 0.000414
NOISE_LEVELS_8 := 0.01 0.002 0.000414
NOISE_SWEEP = $(BIN)/biflag sweep --seeds 10 --out runs/noise $(SWEEP_ARGS)
sweep-noise: $(STAMP)
	if [ -d pending/noise/runs ]; then mkdir -p runs/noise && cp -Rn pending/noise/runs/. runs/noise/; fi
	for mode in S N; do \
	  for kT in $(NOISE_LEVELS_5); do $(NOISE_SWEEP) --rb 5 --mode $$mode --kT $$kT || exit 1; done; \
	  for kT in $(NOISE_LEVELS_8); do $(NOISE_SWEEP) --rb 8 --mode $$mode --kT $$kT || exit 1; done; \
	done
	$(NOISE_SWEEP) --rb 8 --mode S --kT 0.003

## make sweep-noise-averaged: the protocol that averages the noise (issue 33): each generation's fitness is the
## mean over K = 8 thermal realizations shared by the population, at kT 0.01 for R_b 5 S and R_b 8 N, 5 seeds each,
## into runs/noise beside the one-draw runs (their folders end in _K8_seed*). K: at kT 0.01 one policy's fitness
## spreads between realizations about 7 times as much as the population's policies differ in one, so the mean
## needs (7)^2 ~ 50 draws to bring the two level; 8 is the most the protocol allows (docs/thermal-noise.md).
## The two sweeps run side by side, so that neither leaves a core idle on its last run.
NOISE_AVERAGED = $(BIN)/biflag sweep --seeds 5 --kT 0.01 --realizations 8 --out runs/noise $(SWEEP_ARGS)
sweep-noise-averaged: $(STAMP)
	if [ -d pending/noise/runs ]; then mkdir -p runs/noise && cp -Rn pending/noise/runs/. runs/noise/; fi
	$(NOISE_AVERAGED) --rb 5 --mode S & first=$$!; $(NOISE_AVERAGED) --rb 8 --mode N; second=$$?; \
	  wait $$first && exit $$second

## make study-noise: the noise study's long records (biflag/analysis/noise_levels.py): every best noise-free
## policy at every level, 64 records of 10^5 steps (up to 256 where a bracket is undecided), computed in
## runs/noise_levels/ (resumable: a rerun computes only what is missing; pending/noise_levels/, committed while it
## runs, is copied back first), then shipped into data/noise_levels/ with its manifest. make paper reads it.
study-noise: $(STAMP)
	if [ -d pending/noise_levels ]; then mkdir -p runs/noise_levels && cp -Rn pending/noise_levels/. runs/noise_levels/; fi
	$(BIN)/python -m biflag.analysis.noise_levels

## make study-representatives: every noise-trained run and its twin represented by its best candidate in 64
## held-out realizations, then compared in 256 more (biflag/analysis/representatives.py), computed in
## runs/noise_representatives/ (resumable per group) and shipped into data/noise_representatives/ with its manifest.
study-representatives: $(STAMP)
	$(BIN)/python -m biflag.analysis.representatives

## make pending-noise: ship the finished runs of a noise sweep still in progress into pending/noise/ (committed),
## so that a new machine resumes it: make sweep-noise copies them back into runs/noise first, and training leaves
## a finished run alone. No analysis reads pending/ (tests/test_data.py checks it); when the sweep is done its runs
## are shipped into data/noise.
pending-noise: $(STAMP)
	$(BIN)/python -m biflag.data.results runs/noise pending/noise

## make sweep-steering: the steering runs of issue 36 (docs/steering.md), into runs/steering: mode N given the
## sensor direction, scored by the reward toward over K = 4 light directions per generation in a window of
## 30,000 steps (3 T_T: a U-turn nearly stopped takes at most 8,200), R_b 5 and 8, 10 seeds each. It checkpoints:
## run again, it resumes (pending/steering/runs, committed while it runs, is copied back first). The two R_b run
## side by side, so that neither leaves a core idle on its last run. About 1.5 h per run on one thread.
STEERING_SWEEP = $(BIN)/biflag sweep --mode N --sense direction --directions 4 --steps 30000 --seeds 10 \
  --out runs/steering $(SWEEP_ARGS)
sweep-steering: $(STAMP)
	if [ -d pending/steering/runs ]; then mkdir -p runs/steering && cp -Rn pending/steering/runs/. runs/steering/; fi
	if [ -d pending/in_progress/steering ]; then mkdir -p runs/steering && cp -Rn pending/in_progress/steering/. runs/steering/; fi
	$(STEERING_SWEEP) --rb 5 & first=$$!; $(STEERING_SWEEP) --rb 8; second=$$?; \
	  wait $$first && exit $$second

## make pending-steering: ship the finished runs of the steering sweep still in progress into pending/steering/
## (committed), and copy each unfinished run's folder, its checkpoint included, into pending/in_progress/steering/
## (resume state only, never read by an analysis: a run takes 1.5 h, too long to start again), so that a new machine
## resumes it (make sweep-steering copies both back first); pause or stop the sweep while it copies. When the sweep
## is done its runs are shipped into data/steering and pending/ is removed.
pending-steering: $(STAMP)
	$(BIN)/python -m biflag.data.results runs/steering pending/steering
	rm -rf pending/in_progress/steering && mkdir -p pending/in_progress/steering
	for run in runs/steering/*/; do [ ! -f $$run/checkpoint.pkl ] || cp -R $$run pending/in_progress/steering/; done

clean:
	rm -rf $(VENV) build
