"""The test suite; a package so that tests/bench (package tests.bench) cannot shadow bench."""
