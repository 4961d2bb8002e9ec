"""The scalar columns of a result's signals, as CSV and MAT files label them: ``block.port`` for a
signal of size 1, ``block.port[0]`` ... ``block.port[n-1]`` for one of size n; and back."""

from __future__ import annotations

import re
from typing import Iterable

_LABEL = re.compile(r"^(?P<name>.+?)(\[(?P<index>\d+)\])?$")


def column_labels(name: str, size: int) -> list[str]:
    """The labels of the ``size`` columns of the signal ``name``."""
    return [name] if size == 1 else [f"{name}[{i}]" for i in range(size)]


def group_columns(labels: Iterable[str]) -> dict[str, list[int]]:
    """Signal name -> the positions of its columns among ``labels``, in their order."""
    groups: dict[str, list[int]] = {}
    for position, label in enumerate(labels):
        groups.setdefault(_LABEL.match(label).group("name"), []).append(position)
    return groups
