# The two commands of the README:  make demo  (install + run the main job)  and  make test.
# Everything installs into .venv inside the repository; system libraries via apt-get (as root).

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
PIP    := $(BIN)/python -m pip --disable-pip-version-check -q
OUT    ?= out

VENV_BPY := .venv-bpy
# Every supported Blender line beside 4.5 above: the add-on tests run on all of them. Blender
# 5.1+ runs Python 3.13, so those bpy wheels install into a Python 3.13 venv.
BPY_OTHERS := 4.2.23 5.0.1 5.2.3 5.3.1
BPY_ON_313 := 5.2.3 5.3.1
# the first Python 3.13 that runs: pyenv's (its shim on PATH may not be active), else python3.13 on PATH
PYTHON313 ?= $(shell for p in $$(ls -d $$(pyenv root 2>/dev/null)/versions/3.13*/bin/python3.13 2>/dev/null) $$(command -v python3.13); do $$p -c '' 2>/dev/null && echo $$p && break; done)
bpy_python = $(if $(filter $(1),$(BPY_ON_313)),$(PYTHON313),$(PYTHON))

.PHONY: demo test system-deps extension clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip

# runtime: the engine with text and inference dependencies
$(VENV)/.installed-run: pyproject.toml | $(BIN)/python
	$(PIP) install -e ".[text,cli]"
	touch $@

# tests also need torch (CPU build, pinned) for the export/equivalence tests, and pytest
$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(PIP) install "torch==2.13.0"
	$(PIP) install -e ".[text,cli,plots,train,test,images]"
	touch $@ $(VENV)/.installed-run

# Blender as a Python module for the add-on tests, in its own venv: bpy 4.5 pins numpy < 2,
# which the constraint keeps spaCy's dependencies from upgrading
$(VENV_BPY)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV_BPY)
	$(VENV_BPY)/bin/python -m pip --disable-pip-version-check -q install "bpy==4.5.15"
	echo "numpy==1.26.4" > $(VENV_BPY)/constraints.txt
	$(VENV_BPY)/bin/python -m pip --disable-pip-version-check -q install -c $(VENV_BPY)/constraints.txt -e ".[text,test]"
	touch $@

# keep whichever numpy the bpy wheel brought: spaCy's dependencies must not move it
$(VENV_BPY)-%/.installed: pyproject.toml
	@test -n "$(call bpy_python,$*)" || { echo "make: bpy $* needs Python 3.13 (python3.13 on PATH or pyenv's 3.13.x): none found"; exit 1; }
	$(call bpy_python,$*) -m venv $(VENV_BPY)-$*
	$(VENV_BPY)-$*/bin/python -m pip --disable-pip-version-check -q install "bpy==$*"
	$(VENV_BPY)-$*/bin/python -c "import numpy; print('numpy==' + numpy.__version__)" > $(VENV_BPY)-$*/constraints.txt
	$(VENV_BPY)-$*/bin/python -m pip --disable-pip-version-check -q install -c $(VENV_BPY)-$*/constraints.txt -e ".[text,test]"
	touch $@

system-deps:
	./scripts/install-system-deps.sh

demo: system-deps $(VENV)/.installed-run
	$(BIN)/pgt2m demo --out $(OUT)

# each add-on suite runs ~2 minutes: a hung Blender fails the run instead of holding CI
bpy_test = timeout --kill-after=30 1200 $(1)/bin/python -m pytest -q tests/test_blender_*.py

test: system-deps $(VENV)/.installed-test $(VENV_BPY)/.installed $(BPY_OTHERS:%=$(VENV_BPY)-%/.installed)
	./scripts/fetch-test-data.sh
	$(BIN)/python -m pytest -q
	@echo "add-on tests on bpy 4.5.15:"
	$(call bpy_test,$(VENV_BPY))
	for v in $(BPY_OTHERS); do echo "add-on tests on bpy $$v:"; $(call bpy_test,$(VENV_BPY)-$$v) || exit 1; done

# dist/pgt2m-<version>-<platform>.zip: the Blender extension with the engine, assets and wheels
extension: $(VENV_BPY)/.installed
	$(VENV_BPY)/bin/python scripts/build_extension.py

clean:
	rm -rf $(VENV) $(VENV_BPY) $(BPY_OTHERS:%=$(VENV_BPY)-%) $(OUT)
