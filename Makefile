# make demo: set up .venv and run the main job; make test: set up .venv and run the tests.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: setup demo test bench clean

setup: $(VENV)/.installed

$(VENV)/.installed: requirements.txt constraints.txt setup.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -r requirements.txt -c constraints.txt
	$(BIN)/python -m pip install -q --no-deps -e .
	touch $@

# DDS stays on this host unless the caller says otherwise
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

demo: setup
	mkdir -p out
	$(BIN)/amb experiment --config config/case_study.yaml --set beta=135 --json > out/experiment_beta135.json
	$(BIN)/amb experiment --config config/case_study.yaml --set beta=-135 --json > out/experiment_beta-135.json
	$(BIN)/amb sim --config config/case_study.yaml --plot out/case_study.png --out out/case_study.npz
	$(BIN)/amb sim --config config/case_study.yaml --set beta=-135 --plot out/case_study_beta-135.png
	$(BIN)/amb flash --config config/case_study.yaml --set f_c=15000 --plot out/flash_15kN.png
	$(BIN)/amb sweep --config config/case_study.yaml --out out/sweep

test: setup
	$(BIN)/python -m pytest -q test

bench: setup
	$(BIN)/python bench/bench_kernel.py
	$(BIN)/python bench/bench_ros.py
	$(BIN)/python bench/bench_analyze.py

clean:
	rm -rf $(VENV) out build install log
