"""Shared test set-up: the compiled kernels are loaded (on a fresh checkout: compiled, once) and their
fast paths' self-checks run once per test session, before the first test, so that no single test is
charged for it and every test sees the fast paths decided (uavsim.fastpath)."""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session", autouse=True)
def _fast_paths_decided():
    from uavsim.info import check_fast_paths

    check_fast_paths()
