# povballoon — two set-up commands: `make render` and `make test`.
# Both bootstrap what is missing: a .venv with the package, and POV-Ray 3.7
# with the default CJK font (apt-get, as root or through sudo).

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
SPEC   ?= specs/puff.yaml
OUT    ?= out/$(basename $(notdir $(SPEC)))
APT_PACKAGES := povray fonts-wqy-microhei
# the export tests' independent readers: three.js in Chromium, the Khronos glTF validator (node)
WEB := tests/web

.PHONY: render test bench system-deps physics-deps test-deps venv clean golden docs editor-screenshot

render: venv system-deps
	$(BIN)/povballoon render $(SPEC) -o $(OUT)

test: venv system-deps test-deps
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

bench: venv system-deps
	$(BIN)/pip install -q -e '.[bench]'
	$(BIN)/python bench/run.py
	$(BIN)/python bench/editor.py
	$(BIN)/python bench/design.py
	$(BIN)/python bench/solver.py
	$(BIN)/python bench/dynamics.py
	$(BIN)/python bench/twisting.py

# The README's picture of the editor, taken by its browser test (a small palette PNG).
editor-screenshot: venv system-deps test-deps
	POVBALLOON_EDITOR_SCREENSHOT=$(CURDIR)/docs/editor.png $(BIN)/python -m pytest -q tests/test_editor_browser.py
	$(BIN)/python -c "from PIL import Image; p='docs/editor.png'; Image.open(p).convert('RGB').resize((960, 570), Image.LANCZOS).quantize(96).save(p, optimize=True)"

# Regenerate the golden .pov files under tests/golden (review the diff!).
golden: venv
	$(BIN)/python -m pytest -q tests/test_emit.py --update-golden

# Regenerate docs/reference.md from the storyboard's key declarations.
docs: venv
	$(BIN)/python -c "from povballoon.storyboard import reference_markdown as r; open('docs/reference.md', 'w', encoding='utf-8').write('# Storyboard reference\\n\\n' + r())"

venv: $(VENV)/.installed

# The membrane solver's sparse Cholesky: CHOLMOD (SuiteSparse) through scikit-sparse (the
# 'physics' extra), which builds against Debian's libsuitesparse-dev; a serial OpenBLAS makes
# its supernodal kernels ~2x faster than the reference BLAS.  physics-deps apt-gets them as
# system-deps does povray; where it cannot (no root, no sudo) the extra is left out and the
# solver uses SciPy's SuperLU (povballoon/physics/linear.py), with a note, not a failure.
CHOLMOD_H := /usr/include/suitesparse/cholmod.h
$(VENV)/.installed: pyproject.toml | physics-deps
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	@if [ -f $(CHOLMOD_H) ]; then $(BIN)/python -m pip install -q -e '.[physics]' || \
	  echo "note: scikit-sparse did not build; the membrane solver uses SuperLU"; \
	else echo "note: no $(CHOLMOD_H) (libsuitesparse-dev); the membrane solver uses SuperLU"; fi
	touch $@

physics-deps:
	@($(call apt_install,$(if $(wildcard $(CHOLMOD_H)),,libsuitesparse-dev) \
	  $(if $(wildcard /usr/lib/x86_64-linux-gnu/openblas-serial/libblas.so.3 /usr/lib/*/openblas-pthread/libblas.so.3),,libopenblas0-serial))) || \
	  echo "note: without libsuitesparse-dev the membrane solver falls back to SciPy's SuperLU"

# apt-get install the Debian packages named in $(1) (as root, or through sudo).
define apt_install
	if [ -n "$(strip $(1))" ]; then \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; \
	  elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then SUDO="sudo"; \
	  else echo "povballoon needs: $(strip $(1))"; \
	       echo "install them with:  sudo apt-get update && sudo apt-get install -y $(strip $(1))"; exit 1; fi; \
	  echo "installing $(strip $(1)) with apt-get"; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $(1) >/dev/null; \
	fi
endef

system-deps:
	@$(call apt_install,$(if $(shell command -v povray),,povray) \
	  $(if $(wildcard /usr/share/fonts/truetype/wqy/wqy-microhei.ttc),,fonts-wqy-microhei))

# Chromium and node/npm from Debian, then three.js and gltf-validator from the npm
# registry at the versions of $(WEB)/package-lock.json (npm ci; again when the lock changes).
test-deps:
	@$(call apt_install,$(if $(shell command -v chromium),,chromium) $(if $(shell command -v npm),,npm))
	@[ $(WEB)/node_modules/.package-lock.json -nt $(WEB)/package-lock.json ] || \
	  npm ci --prefix $(WEB) --no-audit --no-fund --loglevel=error

clean:
	rm -rf out build dist *.egg-info
