"""Benchmarks of the project against itself and its peers (`make bench`); not part of the wheel."""
