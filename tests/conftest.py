"""Shared fixtures."""

import pytest


@pytest.fixture(scope="session")
def c_fmu(tmp_path_factory):
    """c_fmu(model, version, kind="both") -> Path: a test FMU of fmus.testmodels, compiled
    from C once per test session (into a session temp folder)."""
    from fmus.testmodels import build_fmu

    out_dir = tmp_path_factory.mktemp("c_fmus")

    def build(model: str, version: str, kind: str = "both"):
        return build_fmu(model, version, kind, out_dir=out_dir)

    return build
