# The two set-up commands of the README: `make demo` and `make test`.
# Both create .venv and install the project; `make test` also installs the Debian
# packages the suite needs (avr toolchain, simavr, chromium) when run as root.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
HIL := $(VENV)/bin/hil
STAMP := $(VENV)/.installed

DEB_PACKAGES := gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev chromium socat
# Sub-projects with a Makefile of their own (C codec tests, firmware, virtual board).
C_DIRS := $(patsubst %/Makefile,%,$(wildcard firmware_proto/*/Makefile))

.PHONY: all venv system-deps build test demo bench clean

all: test

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,live,sweep]'
	touch $@

venv: $(STAMP)

# Installs only what is missing, so a machine that has everything asks no mirror.
system-deps:
	@missing=""; for p in $(DEB_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'install ok installed' || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing Debian packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	  else \
	    echo "warning: missing Debian packages (run as root to install):$$missing"; \
	  fi; \
	fi

build: system-deps
	@for d in $(C_DIRS); do $(MAKE) --no-print-directory -C $$d || exit 1; done

test: venv system-deps build
	$(PY) -m pytest

demo: venv
	$(HIL) demo

bench: venv build
	$(HIL) perf all

clean:
	@for d in $(C_DIRS); do $(MAKE) --no-print-directory -C $$d clean; done
	rm -rf $(VENV) build *.egg-info
