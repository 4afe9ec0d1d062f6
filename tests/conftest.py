"""Shared test set-up: single-threaded numerics (the machine has 2 cores and tests run beside
other work) and no files outside the test's temporary folders."""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
# The tests build dozens of problem shapes; compiling each one's derivative kernels would add
# 5-12 s apiece, so they run on CasADi's virtual machine (the same values). Set, not defaulted:
# a shell's SLUNG_COMPILE must not send the suite into the user's cache. tests/test_kernels.py
# compiles on purpose, into a private cache.
os.environ["SLUNG_COMPILE"] = "0"

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(autouse=True)
def _private_dataset_home(tmp_path_factory, monkeypatch):
    # Minari and SB3 write to the home folder and the temp dir unless told otherwise
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path_factory.mktemp("minari")))
    # the environments' plan cache: one private folder per test session
    monkeypatch.setenv("SLUNG_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "slung-cache"))


# ---- the paper scenarios, planned once per test session ----------------------------------------
# Every module that needs the default plan of paper-sim1 or paper-sim2 takes these fixtures
# rather than planning its own. The plans are also put into the environments' plan memory
# (slung.envs.scenarios.plan_for), so an environment made on paper-sim2 flies the same plan.
# Tests must not modify them in place.


def _planned(name: str):
    import slung
    from slung.envs import scenarios

    scenario = slung.Scenario.load(name)
    plan = slung.plan(scenario)
    assert plan.success, (name, plan.status, plan.message)
    scenarios._PLANS.setdefault(scenario.to_toml(), plan)
    return plan


@pytest.fixture(scope="session")
def sim1():
    import slung

    return slung.Scenario.load("paper-sim1")


@pytest.fixture(scope="session")
def sim2():
    import slung

    return slung.Scenario.load("paper-sim2")


@pytest.fixture(scope="session")
def sim1_plan():
    return _planned("paper-sim1")


@pytest.fixture(scope="session")
def sim2_plan():
    return _planned("paper-sim2")
