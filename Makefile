# The two commands of the README:  make demo  (install + run the main job)  and  make test.
# Everything installs into .venv inside the repository; system libraries via apt-get (as root).

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
PIP    := $(BIN)/python -m pip --disable-pip-version-check -q
OUT    ?= out

.PHONY: demo test system-deps clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip

# runtime: the engine with text and inference dependencies
$(VENV)/.installed-run: pyproject.toml | $(BIN)/python
	$(PIP) install -e ".[text]"
	touch $@

# tests also need torch (CPU build, pinned) for the export/equivalence tests, and pytest
$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(PIP) install "torch==2.13.0"
	$(PIP) install -e ".[text,train,test,images]"
	touch $@ $(VENV)/.installed-run

system-deps:
	./scripts/install-system-deps.sh

demo: system-deps $(VENV)/.installed-run
	$(BIN)/pgt2m demo --out $(OUT)

test: system-deps $(VENV)/.installed-test
	./scripts/fetch-test-data.sh
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV) $(OUT)
