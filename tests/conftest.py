"""Shared fixtures: the paper robot, seeded random states."""

from __future__ import annotations

import numpy as np
import pytest

import fuzzyquad as fq


@pytest.fixture(scope="session")
def robot():
    return fq.load_robot("paper")


@pytest.fixture(scope="session")
def literal_robot():
    return fq.load_robot("paper-literal")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def random_state(robot, rng, *, spread=0.3, speed=1.0):
    """A bent-knee pose near standing, perturbed, with random velocities."""
    q = fq.model.standing_pose(robot, 1.0, foot_offsets=(0.05, -0.05, 0.1, -0.1))
    q = q + spread * rng.uniform(-1, 1, size=11)
    qd = speed * rng.normal(size=11)
    return q, qd


def null_space(J):
    """Orthonormal basis of the null space of J (SVD)."""
    if J.size == 0:
        return np.eye(J.shape[1])
    _, s, vt = np.linalg.svd(J)
    rank = int(np.sum(s > 1e-12 * s.max()))
    return vt[rank:].T
