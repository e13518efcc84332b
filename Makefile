# The README's commands. Everything installs itself into .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: test paper bench train sweep clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

## make test: the whole test suite
test: $(STAMP)
	$(BIN)/python -m pytest

## make paper: regenerate every figure and number from data/ (never retrains)
paper: $(STAMP)
	$(BIN)/python -m biflag.paper

## make bench: compiled kernel vs plain reference, per-generation time
bench: $(STAMP)
	$(BIN)/biflag bench

## make train / make sweep: retrain from scratch (hours for the full sweep)
train: $(STAMP)
	$(BIN)/biflag train --rb 6 --mode S --seed 0 --out runs --resume

sweep: $(STAMP)
	$(BIN)/biflag sweep --rb 3 4 5 6 7 8 --mode S N --seeds 20 --out runs

clean:
	rm -rf $(VENV) build
