# The two commands of the README: `make demo` and `make test`. Each creates the virtual
# environment (and installs the Debian packages the tests need, when root) if missing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-loaded lint unit vm bench clean constraints

$(STAMP): pyproject.toml constraints.txt
	scripts/debian-packages
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[sim,test,viz]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/morca demo --scenario fig13 --out out/fig13

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

# The suite on every core (pytest-xdist; TEST_WORKERS=1 runs it in this process). A
# module's tests stay on one worker: several share one expensive fixture (a demo run).
TEST_WORKERS ?= auto

unit: $(STAMP)
	$(BIN)/pytest -n $(TEST_WORKERS) --dist loadfile -m "not socketcan"

# The socketcan part of the suite on a real kernel vcan0: natively where the kernel has
# vcan, otherwise inside a qemu VM (scripts/vcan-vm explains when and why it skips).
vm: $(STAMP)
	VCAN_VM_REQUIRED=$${VCAN_VM_REQUIRED:-$${CI:+1}} \
	    scripts/vcan-vm $(BIN)/pytest -p no:hypothesispytest -m socketcan tests/*/test_*socketcan*.py

# lint, then the suite and the socketcan part side by side (the VM is one more core's
# work; its output is kept in .vm/last-run.log and printed after the suite's): the
# socketcan part runs and reports even when the suite failed, and the target fails when
# either did. It prints its wall time.
test: lint
	@start=$$(date +%s); status=0; mkdir -p .vm; \
	setsid $(MAKE) --no-print-directory vm >.vm/last-run.log 2>&1 & vm=$$!; \
	trap 'kill -TERM -- -$$vm 2>/dev/null; exit 130' INT TERM; \
	$(MAKE) --no-print-directory unit || status=$$?; \
	echo "make test: the suite is done; the socketcan part (make vm):"; \
	wait $$vm || status=$$?; \
	cat .vm/last-run.log; \
	echo "make test: $$(( $$(date +%s) - start )) s of wall time, exit status $$status"; \
	exit $$status

# `make test` beside two CPU-bound load processes (scripts/cpu-load), which stop by
# themselves after LOAD_S seconds (default 3600) or when the suite ends.
test-loaded: $(STAMP)
	scripts/cpu-load --processes 2 --seconds $${LOAD_S:-3600} -- $(MAKE) --no-print-directory test

bench: $(STAMP)
	scripts/bench --out bench.json

clean:
	rm -rf $(VENV) build *.egg-info .mypy_cache .ruff_cache .pytest_cache .hypothesis .vm

# Re-pin constraints.txt to the newest versions pyproject.toml allows (a throw-away venv
# without the constraints), then `make clean test` to see whether they pass.
constraints:
	rm -rf .venv-latest
	$(PYTHON) -m venv .venv-latest
	.venv-latest/bin/python -m pip install --quiet --upgrade pip
	.venv-latest/bin/python -m pip install --quiet -e '.[sim,test,viz]'
	{ sed -n '/^#/p' constraints.txt; .venv-latest/bin/python -m pip freeze --exclude-editable; } > constraints.txt.new
	mv constraints.txt.new constraints.txt
	rm -rf .venv-latest
