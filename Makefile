# The two commands of the README's quick start, and the helpers they use.
PYTHON ?= python3
PIP = $(PYTHON) -m pip install --disable-pip-version-check -q

.PHONY: demo test install install-test lint

install:
	$(PIP) -e .

# depth (open3d) so that both plane-fit backends are tested; .ci/run installs its system libraries.
install-test:
	$(PIP) -e '.[test,render,depth]'

# The main job on the bundled data: every container's level and volume in data/fixtures.
demo: install
	$(PYTHON) -m geolevel.cli demo data/fixtures --out out/demo

# Install what the tests need, then run them (strict runner, doctests included).
test: install-test
	$(PYTHON) -m pytest -q -p no:cacheprovider

lint:
	$(PYTHON) -m ruff check geolevel tests
