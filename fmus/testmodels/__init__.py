"""Test FMUs written in C here, compiled at test time (see README.md in this folder).

from fmus.testmodels import build_fmu, spec, MODELS
path = build_fmu("ball", "2.0")              # fmus/build/testmodels/ball-2.0-both.fmu
path = build_fmu("lag", "1.0", "cs", tmp)    # FMI 1.0 needs one FMU per kind
spec("ball").start("h")                      # 1.0
"""

from __future__ import annotations

from .build import build_fmu
from .models import SPECS
from .spec import ModelSpec, Var

MODELS: tuple[str, ...] = tuple(SPECS)


def spec(model: str) -> ModelSpec:
    """The Python description of a test model (treat it as read-only)."""
    try:
        return SPECS[model]
    except KeyError:
        raise ValueError(f"unknown test model {model!r}; the models are {', '.join(MODELS)}") from None


def variants() -> list[tuple[str, str, str]]:
    """Every (model, fmi_version, kind) that build_fmu accepts."""
    return [(name, version, kind) for name, s in SPECS.items() for version in s.versions for kind in s.kinds(version)]


__all__ = ["MODELS", "ModelSpec", "Var", "build_fmu", "spec", "variants"]
