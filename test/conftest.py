"""Test session set-up: single-threaded BLAS as in the entry points."""
from coni_tracker.runtime import limit_blas_threads

limit_blas_threads()


def pytest_configure(config):
    config.addinivalue_line('markers', 'slow: long experiments, not in the default test run')
