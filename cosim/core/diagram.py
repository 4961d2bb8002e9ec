"""Diagrams: blocks connected by port name, validated as a whole.

::

    d = Diagram("first_order")
    d.add(Constant("ref", value=1.0))
    d.add(Integrator("plant", x0=0.0))
    d.connect("ref.y", "plant.u")
    d.validate()            # raises DiagramError listing every problem at once

A port is named ``"block.port"``; one element of a vector port ``"block.port[i]"`` (0-based,
always): ``d.connect("a.y[2]", "b.u[0]")`` carries one value. An element name of a port (an
FMU's variable, ``Port.element_names``) that is no such port name connects too: ``"n.body.v"``
(port ``body_v``), ``"n.z[3]"`` (port ``z_3_``); ``connections`` holds the port form. (An FMU
vector ``q[1]`` .. ``q[n]`` is the port ``q``, and ``"n.q[1]"`` its element 1, the FMU's ``q[2]``:
``FmuBlock.variable_port`` maps FMU names.) An input fed
element by element takes its other elements from its default. ``add`` and ``connect`` only record;
``validate`` (called by
``cosim.Simulation`` and ``cosim.Subsystem``) checks the whole diagram and reports every problem in
one ``DiagramError``: unknown blocks or ports, outputs used as destinations and inputs as sources,
size mismatches, type mismatches (a connection may only widen: boolean -> integer -> real), inputs
with two sources, unconnected inputs without a default, duplicate block
names and output dependencies on undeclared inputs.
"""

from __future__ import annotations

import re
from typing import Iterable

from cosim.core.block import IMPLICIT_CONVERSIONS, Block, Port, check_name
from cosim.errors import BlockError, DiagramError


_ELEMENT = re.compile(r"^(?P<port>.+)\[(?P<index>\d+)\]$")


def split_port(name: str) -> tuple[str, str]:
    """``"block.port"`` -> ``("block", "port")``; raises ValueError when there is no dot."""
    block, sep, port = name.partition(".")
    if not sep or not block or not port:
        raise ValueError(f"'{name}' is not a port name of the form 'block.port'")
    return block, port


def split_element(name: str) -> tuple[str, int | None]:
    """``"block.port[i]"`` -> ``("block.port", i)``; ``"block.port"`` -> ``("block.port", None)``."""
    match = _ELEMENT.match(name)
    return (match["port"], int(match["index"])) if match else (name, None)


def block_of(name: str) -> str:
    """The block part of ``"block.port"`` (the whole name when there is no dot)."""
    return name.partition(".")[0]


def converts(source_type: str, destination_type: str) -> bool:
    """True when a connection may carry a value of ``source_type`` into an input of ``destination_type``."""
    return source_type == destination_type or (source_type, destination_type) in IMPLICIT_CONVERSIONS


class Diagram:
    """Blocks (``blocks``: name -> Block, in insertion order) and their connections
    (``connections``: list of (source "block.output", destination "block.input"))."""

    def __init__(self, name: str):
        self.name = check_name("diagram", name)
        self.blocks: dict[str, Block] = {}
        self.connections: list[tuple[str, str]] = []
        self._duplicates: list[str] = []
        self._unresolved: set[int] = set()
        """Connections made before a block they name was added: resolved by ``validate``."""

    def add(self, block: Block) -> Block:
        """Add ``block`` and return it (a second block of the same name is reported by ``validate``)."""
        if not isinstance(block, Block):
            raise DiagramError(self.name, [f"add() takes a cosim.Block, got {type(block).__name__}"])
        if block.name in self.blocks:
            self._duplicates.append(block.name)
        else:
            self.blocks[block.name] = block
        return block

    def connect(self, source: str, destination: str) -> None:
        """Connect the output ``source`` ("block.port") to the input ``destination`` ("block.port")."""
        for role, name in (("source", source), ("destination", destination)):
            if not isinstance(name, str):
                raise DiagramError(self.name, [f"connect() {role} must be a 'block.port' string, got {name!r}"])
        if not all(block_of(name) in self.blocks for name in (source, destination)):
            self._unresolved.add(len(self.connections))
        self.connections.append((self.resolve(source), self.resolve(destination)))

    def resolve(self, name: str) -> str:
        """``name`` as a port of its block ("block.port", "block.port[i]"), or the element name of
        one ("n.body.v" -> "n.body_v", "n.z[3]" -> "n.z_3_") as that port; else unchanged."""
        block_name, _, rest = name.partition(".")
        block = self.blocks.get(block_name)
        if block is None or not rest:
            return name
        if split_element(rest)[0] in block.input_ports or split_element(rest)[0] in block.output_ports:
            return name  # a port (an element out of range is validate's error)
        for ports in (block.output_ports, block.input_ports):
            for port in ports.values():
                if port.element_names is not None and rest in port.element_names:
                    if port.size == 1:
                        return f"{block_name}.{port.name}"
                    return f"{block_name}.{port.name}[{port.element_names.index(rest)}]"
        return name

    def port(self, name: str, causality: str) -> Port:
        """The ``Port`` called ``name`` ("block.port", or "block.port[i]" for one of its elements)
        with ``causality`` "input" or "output"; raises ValueError with a message naming what is wrong."""
        whole, index = split_element(name)
        block_name, port_name = split_port(whole)
        block = self.blocks.get(block_name)
        if block is None:
            raise ValueError(f"unknown block '{block_name}' in '{name}'")
        ports, other = (
            (block.input_ports, block.output_ports) if causality == "input" else (block.output_ports, block.input_ports)
        )
        if port_name in ports:
            if index is not None and index >= ports[port_name].size:
                raise ValueError(
                    f"'{name}': element {index} is out of range (port '{whole}' has "
                    f"{ports[port_name].size} element(s), numbered from 0)"
                )
            return ports[port_name]
        if port_name in other:
            raise ValueError(f"'{name}' is an {other[port_name].causality}, not an {causality}")
        raise ValueError(
            f"block '{block_name}' has no port '{port_name}' (its {causality}s: {', '.join(ports) or 'none'})"
        )

    def validate(self, exposed_inputs: Iterable[str] = ()) -> None:
        """Raise ``DiagramError`` listing every problem of the diagram.

        ``exposed_inputs`` are inputs ("block.port") fed from outside (by an enclosing
        ``Subsystem``): they count as connected.
        """
        for i in sorted(self._unresolved):
            source, destination = self.connections[i]
            self.connections[i] = (self.resolve(source), self.resolve(destination))
        self._unresolved.clear()
        problems = [f"duplicate block name '{name}'" for name in self._duplicates]
        for block in self.blocks.values():
            for output in block.output_ports:
                try:
                    block.direct_dependencies(output)
                except BlockError as exc:
                    problems.append(str(exc))
        sources: dict[str, list[str]] = {}
        for name in exposed_inputs:
            sources.setdefault(name, []).append("(outside the diagram)")
        for source, destination in self.connections:
            try:
                out_port = self.port(source, "output")
            except ValueError as exc:
                problems.append(f"connection {source} -> {destination}: source {exc}")
                out_port = None
            try:
                in_port = self.port(destination, "input")
            except ValueError as exc:
                problems.append(f"connection {source} -> {destination}: destination {exc}")
                continue
            sources.setdefault(destination, []).append(source)
            out_size = None if out_port is None else (1 if split_element(source)[1] is not None else out_port.size)
            in_size = 1 if split_element(destination)[1] is not None else in_port.size
            if out_size is not None and out_size != in_size:
                problems.append(
                    f"connection {source} -> {destination}: size mismatch "
                    f"({source} has {out_size}, {destination} has {in_size})"
                )
            if out_port is not None and not converts(out_port.type, in_port.type):
                problems.append(
                    f"connection {source} -> {destination}: type mismatch ({source} is "
                    f"{out_port.type}, {destination} is {in_port.type}; a connection only "
                    "widens boolean -> integer -> real)"
                )
        elements: dict[str, set[int]] = {}
        for destination, srcs in sources.items():
            if len(srcs) > 1:
                problems.append(f"input {destination} has {len(srcs)} sources: {', '.join(srcs)}")
            whole, index = split_element(destination)
            if index is not None:
                elements.setdefault(whole, set()).add(index)
        for whole in elements:
            if whole in sources:
                problems.append(f"input {whole} is connected both as a whole and element by element")
        for block_name, block in self.blocks.items():
            for port in block.input_ports.values():
                name = f"{block_name}.{port.name}"
                missing = sorted(set(range(port.size)) - elements.get(name, set()))
                if name in sources or port.default is not None:
                    continue
                if name not in elements:
                    problems.append(f"input {name} is not connected and has no default")
                elif missing:
                    problems.append(f"input {name} has no default and its elements {missing} are not connected")
        if problems:
            raise DiagramError(self.name, problems)

    def __repr__(self) -> str:
        return f"Diagram('{self.name}': {len(self.blocks)} blocks, {len(self.connections)} connections)"
