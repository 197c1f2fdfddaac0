# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: venv cholmod test demo bench validate validation-report clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test,cluster,bench]"
	@$(MAKE) --no-print-directory cholmod
	@touch $(STAMP)

# CHOLMOD (scikit-sparse) is the sparse Cholesky where the `mkl` wheel (MKL PARDISO, the
# default back-end) is absent. It has no wheel: it needs the system SuiteSparse headers, which
# we install with apt where we are root. Without either, the solver falls back to scipy's
# SuperLU with a symmetric ordering (slower, same answers).
# CHOLMOD links the system BLAS; Debian's default is the reference BLAS, with which a
# factorisation takes 2x as long as with OpenBLAS (docs/decisions/solver.md), so OpenBLAS is
# installed beside it (it takes over libblas.so.3 through update-alternatives).
cholmod:
	@if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null && ! dpkg -s libopenblas0-pthread >/dev/null 2>&1; then \
	  (DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libopenblas0-pthread >/dev/null 2>&1 \
	   || (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libopenblas0-pthread >/dev/null)) \
	    && echo "OpenBLAS: installed for CHOLMOD" || echo "OpenBLAS: apt install failed; CHOLMOD uses the reference BLAS"; \
	fi
	@if $(PY) -c "import sksparse.cholmod" 2>/dev/null; then echo "CHOLMOD: present"; \
	else \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null && [ ! -f /usr/include/suitesparse/cholmod.h ]; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libsuitesparse-dev libopenblas0-pthread >/dev/null) \
	      || echo "CHOLMOD: apt install of libsuitesparse-dev failed"; \
	  fi; \
	  if [ -f /usr/include/suitesparse/cholmod.h ]; then \
	    $(PY) -m pip install -q "scikit-sparse>=0.4.12,<0.5" && echo "CHOLMOD: installed" \
	      || echo "CHOLMOD: scikit-sparse build failed; using the SuperLU fallback"; \
	  else echo "CHOLMOD: SuiteSparse headers unavailable; using the SuperLU fallback"; fi; \
	fi

test: $(STAMP)
	$(PY) -m pytest -q -m "not slow" -n 2 -p no:cacheprovider

demo: $(STAMP)
	$(VENV)/bin/ratescale demo

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

# The slow tests, then the campaign through a real one-node SLURM on this machine (as root: the
# script installs Debian's slurm-wlm and munge, starts and stops the daemons itself).
validate: $(STAMP)
	$(PY) -m pytest -q -m "slow and not slurm" -p no:cacheprovider
	PY=$(PY) bash tests/campaign/local_slurm.sh

# docs/validation.md, its figures and the reference data beside the store, from the shipped
# realizations of the paper's grid (validation/paper/store); reads only, simulates nothing.
validation-report: $(STAMP)
	$(VENV)/bin/ratescale validation validation/paper/store

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache
