# Quick start: `make run` (results and figures under results/) and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test reproduce bench diagrams clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e ".[test]"
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/drake-lvdt run --out results

test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadfile

reproduce: $(STAMP)
	$(BIN)/drake-lvdt reproduce --out results --jobs 2

bench: $(STAMP)
	$(BIN)/drake-lvdt bench

diagrams: $(STAMP)
	$(BIN)/drake-lvdt diagram --out diagrams

clean:
	rm -rf $(VENV) results
