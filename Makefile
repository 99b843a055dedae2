# Convenience targets; the README's two commands do the same without make.
PY := .venv/bin/python
PIP := .venv/bin/pip
export DVC_NO_ANALYTICS := 1

.PHONY: setup setup-test run test lint format bench clean

.venv/bin/python:
	python3 -m venv .venv

setup: .venv/bin/python
	$(PIP) install -q -c requirements.lock -e .

setup-test: .venv/bin/python
	$(PIP) install -q -c requirements.lock -e '.[test,s3]'

run: setup
	$(PY) -m pipeline repro

test: setup-test
	$(PY) -m pytest -n 2 --dist loadfile

lint: setup-test
	.venv/bin/ruff check pipeline tests
	.venv/bin/ruff format --check pipeline tests

format: setup-test
	.venv/bin/ruff format pipeline tests

bench: .venv/bin/python
	$(PIP) install -q -c requirements.lock -e '.[bench]'
	$(PY) -m pipeline bench

clean:
	rm -rf processed/* reports/drives reports/fleet reports/calibration
