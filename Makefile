# geoillum — `make run` and `make test` work on a fresh clone: each creates .venv with pip first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: install run test bench accuracy schema mutants clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(VENV)/bin/geoillum run configs/default.yaml

test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadfile

bench: $(STAMP)
	@command -v gdaldem >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq gdal-bin) || echo "gdaldem unavailable: gdaldem rows will be skipped"; }
	$(PY) bench/run_all.py

accuracy: $(STAMP)
	$(VENV)/bin/geoillum accuracy --quick

# mutation testing (not in `make test` or CI: an hour or more); MODULES=plan (or a group, or a
# comma-separated list) runs part of it; see docs/mutation.md
MUTANTS_STAMP := $(VENV)/.mutants-stamp
$(MUTANTS_STAMP): $(STAMP) pyproject.toml
	$(PY) -m pip install --quiet -e '.[test,bench,mutants]'
	touch $(MUTANTS_STAMP)

mutants: $(MUTANTS_STAMP)
	$(PY) tools/mutants.py $(if $(MODULES),--only '$(MODULES)') $(MUTANTS_ARGS)

schema: $(STAMP)
	$(PY) -c "from geoillum.config import write_schema; write_schema()"

clean:
	rm -rf outputs .pytest_cache mutants
