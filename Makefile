# The two commands a new user types: `make reproduce` (the paper's experiment on the embedded maps)
# and `make test`. Both install everything they need into .venv first.
# `slambench run` exits 1 when some runs failed (stored as failed rows, which the report counts as unsuccessful):
# the targets go on to the plots and the report then, and stop on 2 (a bad grid) or an interrupt.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PAPER_DATA ?= ../shared/paper-data

.PHONY: install reproduce reproduce-original references benchmark benchmark-time buildings buildings-time tuning sequences test bench lint clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,dask,tuning]"
	@# the extra `field` (Open3D, small_gicp, OpenKarto, Nav2 AMCL) where wheels exist; without it their methods are refused
	$(BIN)/python -m pip install --quiet -e ".[field]" || echo "the extra field did not install here: the methods that wrap the field's libraries are refused"
	touch $(STAMP)

reproduce: $(STAMP)
	@start=$$(date +%s.%N); \
	{ $(BIN)/slambench run configs/paper.yaml --out results/paper || [ $$? -eq 1 ]; } && \
	$(BIN)/slambench plot results/paper && \
	$(BIN)/slambench plot results/paper --x evaluations --log && \
	$(BIN)/slambench report results/paper --claims && \
	end=$$(date +%s.%N) && \
	awk -v s=$$start -v e=$$end 'BEGIN { printf "make reproduce: %.1f s wall-clock (run + plot + report)\n", e - s }'

reproduce-original: $(STAMP)
	@if [ ! -f "$(PAPER_DATA)/roboMap.txt" ]; then \
		echo "make reproduce-original: the paper's original data is not at $(PAPER_DATA)."; \
		echo "It is not part of slambench; set PAPER_DATA=/path/to/paper-data (roboMap.txt, singleScan3.txt,"; \
		echo "robo_kis_map.txt, kis_single_scan0.txt from rnowotniak/qopt problems/slam/slam-data)."; \
		exit 0; \
	fi; \
	{ $(BIN)/slambench run configs/paper-original.yaml --out results/paper-original || [ $$? -eq 1 ]; } && \
	$(BIN)/slambench plot results/paper-original && \
	$(BIN)/slambench report results/paper-original --claims

# The reference solvers next to the paper's five on equal budgets (embedded maps): results/references/.
references: $(STAMP)
	{ $(BIN)/slambench run configs/references.yaml --out results/references || [ $$? -eq 1 ]; } && \
	$(BIN)/slambench report results/references --format html && \
	$(BIN)/slambench report results/references

# The benchmark: 30-instance suites on both maps, the paper's five and the reference solvers, 15 seeds,
# 3900 evaluations per run; figures, the ranked report and its HTML page in results/benchmark/.
benchmark: $(STAMP)
	@start=$$(date +%s.%N); \
	{ $(BIN)/slambench run configs/benchmark.yaml --out results/benchmark || [ $$? -eq 1 ]; } && \
	$(BIN)/slambench plot results/benchmark --kind ecdf && \
	$(BIN)/slambench plot results/benchmark --x evaluations --log && \
	$(BIN)/slambench report results/benchmark --format html --side-by-side csm,karto --side-by-side mcl,amcl && \
	end=$$(date +%s.%N) && \
	awk -v s=$$start -v e=$$end 'BEGIN { printf "make benchmark: %.1f s wall-clock (run + plot + report)\n", e - s }'

# The benchmark under one CPU budget for every method (1 s of search a run, no evaluation budget): the ECDFs over
# CPU seconds, the report (its fixed-time tables lead) and its HTML page in results/benchmark-time/.
benchmark-time: $(STAMP)
	@start=$$(date +%s.%N); \
	{ $(BIN)/slambench run configs/benchmark-time.yaml --out results/benchmark-time || [ $$? -eq 1 ]; } && \
	$(BIN)/slambench plot results/benchmark-time --kind ecdf --x seconds && \
	$(BIN)/slambench report results/benchmark-time --format html --side-by-side csm,karto --side-by-side mcl,amcl && \
	end=$$(date +%s.%N) && \
	awk -v s=$$start -v e=$$end 'BEGIN { printf "make benchmark-time: %.1f s wall-clock (run + plot + report)\n", e - s }'

# The buildings benchmark: the nine standard corrected logs and Killian, checked truth, the benchmark's
# methods; fetches the logs first (a no-op where SLAMBENCH_DATA or the cache holds them): results/buildings/.
buildings: $(STAMP)
	@start=$$(date +%s.%N); \
	$(BIN)/slambench data fetch all && \
	{ $(BIN)/slambench run configs/buildings.yaml --out results/buildings || [ $$? -eq 1 ]; } && \
	$(BIN)/slambench plot results/buildings --kind ecdf && \
	$(BIN)/slambench report results/buildings --format html --side-by-side csm,karto --side-by-side mcl,amcl && \
	end=$$(date +%s.%N) && \
	awk -v s=$$start -v e=$$end 'BEGIN { printf "make buildings: %.1f s wall-clock (fetch + run + plot + report)\n", e - s }'

# The buildings under one CPU budget for every method (1 s of search a run, one seed): the ECDFs over CPU seconds,
# the report (its fixed-time tables lead) and its HTML page in results/buildings-time/.
buildings-time: $(STAMP)
	@start=$$(date +%s.%N); \
	$(BIN)/slambench data fetch all && \
	{ $(BIN)/slambench run configs/buildings-time.yaml --out results/buildings-time || [ $$? -eq 1 ]; } && \
	$(BIN)/slambench plot results/buildings-time --kind ecdf --x seconds && \
	$(BIN)/slambench report results/buildings-time --format html --side-by-side csm,karto --side-by-side mcl,amcl && \
	end=$$(date +%s.%N) && \
	awk -v s=$$start -v e=$$end 'BEGIN { printf "make buildings-time: %.1f s wall-clock (fetch + run + plot + report)\n", e - s }'

# Every method of configs/tuning.yaml tuned on ten Killian instances and judged on held-out ones (Killian's 30 and
# three of each other building): per method its tuned entry, trials, importances, sweep and sensitivity figure;
# results/tuning/held_out.md gathers the held-out tables.
tuning: $(STAMP)
	@start=$$(date +%s.%N); \
	$(BIN)/slambench data fetch all && \
	$(BIN)/slambench tune configs/tuning.yaml --out results/tuning && \
	$(BIN)/slambench plot results/tuning --kind sensitivity && \
	end=$$(date +%s.%N) && \
	awk -v s=$$start -v e=$$end 'BEGIN { printf "make tuning: %.1f s wall-clock (fetch + tune + held-out + plot)\n", e - s }'

# Sequential localisation on three windows of each log (configs/sequences.yaml), tracking and kidnapped: the runs,
# the ECDFs of windows localised against distance and CPU, the track figures of the worst-solved windows, and the
# report (summary.md/csv, report.html) in results/sequences/.
sequences: $(STAMP)
	@start=$$(date +%s.%N); \
	$(BIN)/slambench data fetch all && \
	{ $(BIN)/slambench run configs/sequences.yaml --out results/sequences || [ $$? -eq 1 ]; } && \
	$(BIN)/slambench plot results/sequences --kind ecdf && \
	$(BIN)/slambench plot results/sequences --kind tracks && \
	$(BIN)/slambench report results/sequences --format html && \
	end=$$(date +%s.%N) && \
	awk -v s=$$start -v e=$$end 'BEGIN { printf "make sequences: %.1f s wall-clock (fetch + run + plot + report)\n", e - s }'

# One test process per core (pytest-xdist): the suite is CPU-bound, and CI has 2 cores.
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto

# Every script in bench/; six at a small size (their defaults take minutes to an hour): one csm instance, 5 seeds
# of the machine grid, 20 file maps once, the Dask grids once, the store's 20,000-run folder written directly (not run by run),
# five of Killian's instances for the truth check (the datasets' logs: SLAMBENCH_DATA, by hand).
bench: $(STAMP)
	$(BIN)/python bench/objective.py
	$(BIN)/python bench/algorithms.py
	$(BIN)/python bench/grid.py
	$(BIN)/python bench/suites.py
	$(BIN)/python bench/bnb.py
	$(BIN)/python bench/nearest.py
	$(BIN)/python bench/references.py
	$(BIN)/python bench/startup.py
	$(BIN)/python bench/ert_coverage.py
	$(BIN)/python bench/machine.py --runs 5
	$(BIN)/python bench/csm.py --instances 1
	$(BIN)/python bench/prepare.py --maps 20 --repeat 1
	$(BIN)/python bench/dask_overhead.py --repeat 1
	$(BIN)/python bench/store.py --runs 4 20000 --direct 20000
	$(BIN)/python bench/truth_offsets.py --logs real --queries 5 --out "$${TMPDIR:-/tmp}/slambench-truth-offsets.csv"
	$(BIN)/python bench/prior_chance.py --configs configs/benchmark.yaml

lint: $(STAMP)
	$(BIN)/ruff check slambench tests bench
	$(BIN)/ruff format --check slambench tests bench

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache
