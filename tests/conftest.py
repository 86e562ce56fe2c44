"""Shared test configuration: float64 everywhere, shared reference flights."""

import jax
import pytest

jax.config.update("jax_enable_x64", True)

import jaxboom as jb  # noqa: E402


@pytest.fixture(scope="session")
def paper_params():
    return jb.Params.paper()


@pytest.fixture(scope="session")
def paper_state():
    return jb.State.paper()
