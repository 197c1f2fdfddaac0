# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: venv cholmod test demo bench validate clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test,cluster,bench]"
	@$(MAKE) --no-print-directory cholmod
	@touch $(STAMP)

# CHOLMOD (scikit-sparse) is the fast sparse Cholesky. It has no wheel: it needs the system
# SuiteSparse headers, which we install with apt where we are root. Without it the solver
# falls back to scipy's SuperLU with a symmetric ordering (slower, same answers).
cholmod:
	@if $(PY) -c "import sksparse.cholmod" 2>/dev/null; then echo "CHOLMOD: present"; \
	else \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null && [ ! -f /usr/include/suitesparse/cholmod.h ]; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libsuitesparse-dev >/dev/null) \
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

validate: $(STAMP)
	$(PY) -m pytest -q -m slow -p no:cacheprovider

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache
