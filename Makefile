# The README's quick start names these targets; .ci/run calls `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run browser test lint descriptors data train evaluate hold-out demo clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[test,ray]'
	touch $(STAMP)

# The service with its viewer on the bundled model, fed by a replay of the demo takes:
# open http://localhost:8080 (viewer) and http://localhost:8000/docs (API).
run: $(STAMP)
	$(BIN)/hogcn serve --demo --host 0.0.0.0

# The browser tests need Chromium: installed here when missing and the machine allows it.
browser:
	@command -v chromium >/dev/null || command -v chromium-browser >/dev/null || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing Chromium (apt-get install -y chromium)"; \
	    DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null 2>&1 || \
	    { apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null; }; \
	  else echo "Chromium is missing and cannot be installed here: apt-get install -y chromium (as root)"; fi; }

test: $(STAMP) browser
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

descriptors: $(STAMP)
	$(BIN)/hogcn descriptors build

# The default synthetic dataset (508 takes, seed 0; about 5 minutes on 2 cores).
DATA := data/synth
$(DATA)/manifest.json: | $(STAMP)
	$(BIN)/hogcn data synth --out $(DATA) --takes 508 --seed 0

data: $(DATA)/manifest.json

# Reproduce the bundled checkpoints: every learned method with seed 0, and HO-GCN, w/o Desc, C-TE
# and CAHMP with seeds 1 and 2 too; at a run's first early stop (patience 4) it goes back to its best epoch
# with the learning rate times 0.3, and it ends at its second stop, after 40 epochs or after 90 minutes
# (about 3 hours for all fourteen on 2 cores).
LEARNED := hogcn hogcn-nodesc basegcn hogcn-onehot cte cahmp
train: $(DATA)/manifest.json
	for m in $(LEARNED); do $(BIN)/hogcn train --model $$m --data $(DATA) --out model/checkpoints/$$m.pt --seed 0 --max-minutes 90 || exit 1; done
	for s in 1 2; do for m in hogcn hogcn-nodesc cte cahmp; do \
	  $(BIN)/hogcn train --model $$m --data $(DATA) --out model/checkpoints/$$m-seed$$s.pt --seed $$s --max-minutes 90 || exit 1; done; done

evaluate: $(DATA)/manifest.json
	$(BIN)/hogcn eval --data $(DATA) --out results

# HO-GCN, w/o Desc and C-TE trained without one category and evaluated on it (README, "Results"):
# make hold-out CATEGORY=board (about 30 minutes a seed on 2 cores).
CATEGORY ?= board
SEEDS ?= 0 1
hold-out: $(DATA)/manifest.json
	for s in $(SEEDS); do for m in hogcn hogcn-nodesc cte; do \
	  $(BIN)/hogcn train --model $$m --data $(DATA) --out hold-out/$(CATEGORY)/$$m-seed$$s.pt --seed $$s --hold-out $(CATEGORY) || exit 1; done; done
	$(BIN)/hogcn eval --checkpoints hold-out/$(CATEGORY) --data $(DATA) --out hold-out/$(CATEGORY)/results --hold-out $(CATEGORY)

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache .hypothesis

# The demo takes `make run` streams (committed; 6 synthetic takes, seed 11, about 10 s).
demo: $(STAMP)
	rm -rf capture/demo && $(BIN)/hogcn data synth --out capture/demo --takes 6 --seed 11 --workers 1
