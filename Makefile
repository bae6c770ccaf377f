# One-command setup, tests and the quickstart pipeline. Works on a fresh machine with Python 3.11+.
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
TORCH_VERSION ?= 2.13.0
EXTRAS ?= sim,libero,lang,dev
SCALE ?= cpu
SEEDS ?= 0 1 2 3
STAMP := $(VENV)/.prise-installed

# Measured on 2 CPU cores: without this, CPU training spends a third of its time in page faults.
export GLIBC_TUNABLES := glibc.malloc.mmap_threshold=2147483648:glibc.malloc.trim_threshold=4294967296
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
export HF_HUB_OFFLINE := 1
export TOKENIZERS_PARALLELISM := false

DATA ?= data/libero
DEVICES ?= 1
# Runs at once in a study (Snakemake's --cores; one thread each): 2 on a 2-core machine.
PROCS ?= 1
ABLATIONS ?= vocab_size num_codes dynamics horizon
ABLATION_SEEDS ?= 0 1
# The redone CPU study (issue 32, docs/results.md): its central methods' seeds, and the ablations that
# give each fidelity fix's before / after.
STUDY_SEEDS ?= 0 1 2 3 4 5 6 7
FIDELITY_ABLATIONS ?= token_set act_encoder loss_form demo_draw
# The study's results and stage Is, no other checkpoint (prise.study.archive): a folder to commit, restored first.
RESULTS ?= results/$(SCALE)

.PHONY: setup test quickstart reproduce-metaworld reproduce-cpu-study reproduce-ablations compare-representations reproduce-libero lint format bench clean

setup: $(STAMP)

# Torch goes first, in its own pip call, so nothing pulls a multi-GB CUDA build later.
# The stamp makes a second `make setup` a no-op until pyproject.toml changes.
$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -c "import torch" 2>/dev/null || $(BIN)/pip install --quiet torch==$(TORCH_VERSION)
	$(BIN)/pip install --quiet -e ".[$(EXTRAS)]"
	@touch $(STAMP)

# One pytest worker per core (pytest-xdist), one thread each: the workers already fill the cores, and
# tests that start processes of their own (DDP ranks, a study's runs) would otherwise oversubscribe
# them with spinning OpenMP threads. docs/PERFORMANCE.md has the timings.
test: setup
	OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(BIN)/python -m pytest -q -ra -n auto --dist loadgroup --durations=20

# Demos -> stage I + II -> 5-shot PRISE vs BC on two held-out tasks -> results table (runs/quickstart).
quickstart: setup
	$(BIN)/prise-study quickstart

# The MetaWorld 5-shot study: SCALE=cpu (state, 2 cores) or SCALE=paper (pixels, GPUs); resumable.
reproduce-metaworld: setup
	$(BIN)/prise-study $(SCALE) --seeds $(SEEDS) --results $(RESULTS) --processes $(PROCS)

# The CPU study of docs/results.md in full, resumable, every run archived in results/ as it finishes:
# PRISE, PRISE w/o BPE, BC and ACT pretrained at $(STUDY_SEEDS), BC and ACT from scratch at $(SEEDS);
# then the goal-hidden diagnostic and the fidelity fixes' before / after at $(ABLATION_SEEDS).
reproduce-cpu-study: setup
	$(BIN)/prise-study cpu --seeds $(STUDY_SEEDS) --methods prise prise_nobpe bc_pretrained act_pretrained \
		--results results/cpu --processes $(PROCS)
	$(BIN)/prise-study cpu --seeds $(SEEDS) --methods bc_scratch act --results results/cpu --processes $(PROCS)
	$(BIN)/prise-study cpu_goal_hidden --seeds $(ABLATION_SEEDS) --methods prise prise_nobpe bc_pretrained bc_scratch \
		--results results/cpu_goal_hidden --processes $(PROCS)
	$(BIN)/prise-study cpu_goal_hidden --ablation bc_encoder --seeds $(ABLATION_SEEDS) \
		--results results/cpu_goal_hidden --processes $(PROCS)
	$(BIN)/prise-study cpu --ablation $(FIDELITY_ABLATIONS) --seeds $(ABLATION_SEEDS) --results results/cpu \
		--processes $(PROCS)

# The paper's ablations (PRISE on the same tasks) at $(ABLATION_SEEDS), all in one plan, so no
# core waits at an ablation's end.
reproduce-ablations: setup
	$(BIN)/prise-study $(SCALE) --ablation $(ABLATIONS) --seeds $(ABLATION_SEEDS) --results $(RESULTS) --processes $(PROCS)

# PRISE against bins, FAST, FSQ and RVQ on the CPU study's stage Is, data and protocol (issue 33;
# docs/REPRESENTATIONS.md); its root and archive are the CPU study's, so PRISE's runs are shared.
compare-representations: setup
	$(BIN)/prise-study cpu_representations --seeds $(SEEDS) --results results/cpu --processes $(PROCS)

# The paper's two LIBERO protocols (LIBERO-90 multitask, LIBERO-LONG 5-shot) on LIBERO's downloaded
# libero_90/ and libero_10/ folders under DATA; meant for GPUs (DEVICES per run); resumable.
reproduce-libero: setup
	$(BIN)/prise-study libero --data_dir $(DATA) --seeds $(SEEDS) --devices $(DEVICES)

lint: setup
	$(BIN)/ruff check src tests bench
	$(BIN)/ruff format --check src tests bench

format: setup
	$(BIN)/ruff check --fix src tests bench
	$(BIN)/ruff format src tests bench

bench: setup
	$(BIN)/python bench/data.py
	$(BIN)/python bench/tokenization.py
	$(BIN)/python bench/pretrain.py
	$(BIN)/python bench/rollout.py
	$(BIN)/python bench/stage3.py
	$(BIN)/python bench/study.py

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache .ruff_cache
