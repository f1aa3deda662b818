# The two set-up commands of the README:
#   make demo   creates .venv if missing, installs, runs the paper reproduction into results/
#   make test   installs what the tests need, runs the linters (ruff, mypy) and the whole suite
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip
export MUJOCO_GL ?= egl
export PIP_DISABLE_PIP_VERSION_CHECK = 1

.PHONY: demo test lint bench clean headless-gl

$(PY):
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed: pyproject.toml constraints.txt | $(PY)
	$(PIP) install -q -c constraints.txt -e ".[rl,dist,dev,video]"
	touch $@

demo: $(VENV)/.installed
	$(VENV)/bin/rehab reproduce --out results

# Headless rendering: the tests render rgb_array through Mesa's EGL, and open the "human"
# viewer on a virtual X display (Xvfb); install what is missing (skipped tests otherwise).
headless-gl:
	@{ ldconfig -p | grep -q libEGL_mesa && command -v xvfb-run >/dev/null; } || { command -v apt-get >/dev/null && \
	  (apt-get update -qq && apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri xvfb xauth >/dev/null) \
	  || echo "warning: could not install Mesa EGL / Xvfb; rendering tests will fail or skip"; }

test: lint headless-gl
	$(PY) -m pytest -q

# ruff and mypy: part of `make test` (so of CI), so they stay green
lint: $(VENV)/.installed
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy rehab_env controllers experiments agents

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache
