# Quick start: `make demo` (install, fly the paper's scenarios with PID and ADRC, print the comparison)
# and `make test` (install with the dev extra, ruff, pytest without the slow tests).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-dev

.PHONY: demo test test-all lint bench claims fronts figures clean campaign

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/uavctl demo --out runs/demo

lint: $(STAMP)
	$(BIN)/ruff check uavctl tests tools

test: lint
	$(BIN)/python -m pytest -m "not slow" -q

test-all: lint
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python tools/bench.py

# The paper's claims on 20 paired seeds: docs/claims.md, docs/claims.json, docs/figures/fig5-8, README table.
claims: $(STAMP)
	nice -n 10 $(BIN)/uavctl claims --seeds 20 --workers 2 --out runs/claims

# Pareto fronts of the tuned attitude controllers: docs/tuning_fronts.csv, docs/figures/tuning_fronts.png.
fronts: $(STAMP)
	nice -n 10 $(BIN)/uavctl tune --front

# Every figure in docs/figures that the code draws (the Rerun screenshot is taken by hand).
figures: claims fronts
	nice -n 10 $(BIN)/uavctl batch scenarios/sweeps/jamming_severity.yaml --workers 2 --no-recording --quiet \
		--out runs/figures/sweep
	$(BIN)/uavctl report runs/figures/sweep
	cp runs/figures/sweep/figures/sweep_paper_fig5_jamming_hold_interference_1__factor.png \
		docs/figures/sweep_jamming_severity.png

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache

# The fault campaign (scenarios/campaigns/faults.yaml): every interference kind x sensor x phase, PID and ADRC,
# EKF and complementary, CAMPAIGN_SEEDS seeds (the file's 10, as for the README's numbers), then its report.
CAMPAIGN_SEEDS ?= 10
CAMPAIGN_WORKERS ?= 2
campaign: $(STAMP)
	$(BIN)/uavctl batch scenarios/campaigns/faults.yaml --seeds $(CAMPAIGN_SEEDS) --workers $(CAMPAIGN_WORKERS) --out runs/campaign
	$(BIN)/uavctl report runs/campaign
