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


# Hypothesis draws its examples from a fixed seed (the suite is deterministic: the same examples on every
# run and machine, no example database); HYPOTHESIS_PROFILE=explore searches afresh.
from hypothesis import settings  # noqa: E402

settings.register_profile("deterministic", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))
