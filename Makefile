# jointgym: `make demo` and `make test` are the two ways to start.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The CPU build of torch: an unpinned torch pulls a multi-GB CUDA build.
TORCH_SPEC ?= torch==2.13.0

.PHONY: install demo test lint bench docs clean

install: $(STAMP)

$(STAMP): pyproject.toml jointgym/dynamics/_kernel.c
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -c "import torch" 2>/dev/null || $(BIN)/python -m pip install "$(TORCH_SPEC)"
	$(BIN)/python -m pip install -e ".[dev,docs]"
	touch $(STAMP)

demo: install
	$(BIN)/jointgym benchmark --out reports --force

test: install
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

lint: install
	$(BIN)/ruff check .

bench: install
	$(BIN)/python benchmarks/substep.py
	$(BIN)/python benchmarks/env_throughput.py
	$(BIN)/python benchmarks/env_substeps.py
	$(BIN)/python benchmarks/reward_cost.py
	$(BIN)/python benchmarks/ppo_throughput.py
	$(BIN)/python benchmarks/cli_errors.py

# the site in site/ (strict: a broken link or a missing page fails); the home page is the README
docs: install
	sed 's#](docs/#](#g' README.md > docs/index.md
	$(BIN)/mkdocs build --strict --clean

clean:
	rm -rf $(VENV) build site *.egg-info docs/index.md
