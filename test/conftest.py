"""Test session set-up: single-threaded BLAS as in the entry points; the shared fixtures."""
import pytest

from coni_tracker.runtime import limit_blas_threads

limit_blas_threads()


def pytest_configure(config):
    config.addinivalue_line('markers', 'slow: long experiments, not in the default test run')


@pytest.fixture
def ctx():
    """A fresh rclpy context on the isolated test domain (`ros_support.ros_context`)."""
    import ros_support
    with ros_support.ros_context() as c:
        yield c
