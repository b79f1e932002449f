"""Test suite (a package, so that tests/bench does not shadow the bench package on sys.path)."""
