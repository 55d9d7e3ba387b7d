# Two user-facing targets (see README): `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup demo test clean

$(STAMP): envs/requirements.txt envs/requirements-nodeps.txt pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -r envs/requirements.txt
	$(BIN)/pip install --quiet --no-deps -r envs/requirements-nodeps.txt
	$(BIN)/pip install --quiet --no-deps -e .
	# one npm call: npm removes what a later call does not name. The avatar page bundles three and
	# three-vrm with esbuild; the browser test drives Chromium with playwright-core.
	npm install --silent --no-save --prefix $(VENV)/node gltf-validator@2.0.0-dev.3.10 three@0.187.0 \
		@pixiv/three-vrm@3.5.5 esbuild@0.28.2 playwright-core@1.65.2
	# the body model's data, built once per machine (pfavatar.body.cache): no run pays for it
	$(BIN)/python -c "from pfavatar.body.anny_model import load_anny; load_anny()"
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/snakemake --cores 2 avatar/demo

test: $(STAMP)
	$(BIN)/python -m pytest -q tests

clean:
	rm -rf results .snakemake
