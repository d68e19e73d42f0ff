"""Shared fixtures. Tests may read ../shared (reference notes); the package never does."""

import numpy as np
import pytest

import armik


@pytest.fixture(scope="session")
def planar() -> armik.Arm:
    return armik.Arm.load("planar")


@pytest.fixture(scope="session")
def two_link() -> armik.Arm:
    return armik.Arm.load("planar", lengths=[1.0, 1.0])


def random_reachable(arm: armik.Arm, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """n targets from forward kinematics of seeded random postures within the ranges."""
    rng = np.random.default_rng(seed)
    Q = arm.random_q(rng, n)
    return Q, np.array([arm.forward(q) for q in Q])
