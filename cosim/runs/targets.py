"""What a name in an input file, an event or a start value stands for in a built diagram.

A name is ``BLOCK.NAME``: ``NAME`` is an input port (``plant.u``), one element of one
(``plant.u[2]``, from 0), the FMI name of an FMU's input variable as the system names it
(``ship.force.x``, ``lag.u[1]``: for an FMU its variable names come first, so ``u[1]`` is the
FMI variable, whatever its index base) or a parameter (``gain.k``; an FMU's parameter by its
grouped name or by one FMI variable of it). ``default_block`` (``cosim run X.fmu``) lets names
leave ``BLOCK.`` out, as fmpy's input files do.

``input_target(diagram, name)`` gives an ``InputTarget`` (block, port, element, type, whether
its values are interpolated, what feeds it now) or None when ``name`` is not an input;
``unconnected_inputs(diagram)`` names every input a file may feed. Errors are ``CosimError``
naming what was looked for and what there is.
"""

from __future__ import annotations

from dataclasses import dataclass
from cosim.core.block import Block, Port
from cosim.core.diagram import Diagram, split_element
from cosim.errors import CosimError, cut


@dataclass(frozen=True)
class InputTarget:
    """An input (or one element of it) of ``block``: ``port``, ``element`` (None: the whole port,
    of size 1), the port's ``type``, ``continuous`` (a real input an FMU does not declare
    discrete: interpolated linearly by an input file), and ``source``, the output connected to it
    (None: unconnected)."""

    block: str
    port: str
    element: int | None
    type: str
    continuous: bool
    source: str | None

    @property
    def destination(self) -> str:
        """The input as a connection's destination: ``block.port`` or ``block.port[i]``."""
        return f"{self.block}.{self.port}" + (f"[{self.element}]" if self.element is not None else "")


def split_name(diagram: Diagram, name: str, default_block: str | None = None) -> tuple[Block, str]:
    """(block, the rest of ``name``) of ``BLOCK.NAME``; ``default_block`` when ``name`` names no block."""
    if not isinstance(name, str):
        raise CosimError(f"{name!r} is not a name of the form 'block.name'")
    block_name, dot, rest = name.partition(".")
    if dot and block_name in diagram.blocks and rest:
        return diagram.blocks[block_name], rest
    if default_block is not None:
        return diagram.blocks[default_block], name
    raise CosimError(
        f"'{name}' names no block of the diagram (a name is 'block.port' or 'block.parameter'; blocks: "
        f"{cut(', '.join(diagram.blocks), 300)})"
    )


def input_target(diagram: Diagram, name: str, default_block: str | None = None) -> InputTarget | None:
    """The input ``name`` stands for (see the module docstring), None when it names no input of
    its block; ``CosimError`` when it names no block, or an element out of range."""
    block, rest = split_name(diagram, name, default_block)
    port_name, element = _fmu_input(block, rest)
    if port_name is None:
        whole, element = split_element(rest)
        if whole not in block.input_ports:
            resolved = diagram.resolve(f"{block.name}.{rest}")  # an element name of a native port
            whole, element = split_element(resolved.partition(".")[2])
            if whole not in block.input_ports:
                return None
        port_name = whole
    port = block.input_ports[port_name]
    if element is not None and element >= port.size:
        raise CosimError(
            f"'{name}': element {element} is out of range (input '{block.name}.{port_name}' has "
            f"{port.size} element(s), numbered from 0)"
        )
    if element is None and port.size != 1:
        raise CosimError(
            f"'{name}' is the input '{block.name}.{port_name}' of {port.size} elements: name one "
            f"('{block.name}.{port_name}[0]' .. '[{port.size - 1}]', or its elements' names {_labels(port)})"
        )
    if element is not None and port.size == 1:
        element = None
    return InputTarget(
        block.name,
        port_name,
        element,
        port.type,
        _continuous(block, port, element),
        _source(diagram, block, port, element),
    )


def _fmu_input(block: Block, rest: str) -> tuple[str | None, int | None]:
    """(port, element) of an FMU's input variable ``rest``; (None, None) for another block or name."""
    variable_port = getattr(block, "variable_port", None)
    if variable_port is None:
        return None, None
    try:
        port, element, causality = variable_port(rest)
    except CosimError:
        return None, None
    return (port, element) if causality == "input" else (None, None)


def _labels(port: Port) -> str:
    return cut(", ".join(port.element_labels()), 200)


def _continuous(block: Block, port: Port, element: int | None) -> bool:
    """Whether an input file interpolates the input linearly: a real one, unless an FMU declares
    its variable discrete (as fmpy does)."""
    if port.type != "real":
        return False
    description = getattr(block, "model_description", None)
    if description is None:
        return True
    variable = block.port_variables(port.name)[element or 0] if hasattr(block, "port_variables") else None
    variabilities = {v.name: v.variability for v in description.modelVariables}
    return variabilities.get(variable, "continuous") == "continuous"


def _source(diagram: Diagram, block: Block, port: Port, element: int | None) -> str | None:
    """The output connected to the input (to the whole port or to the element), None if none."""
    whole = f"{block.name}.{port.name}"
    wanted = {whole} if element is None or port.size == 1 else {whole, f"{whole}[{element}]"}
    for source, destination in diagram.connections:
        if destination in wanted or (element is None and split_element(destination)[0] == whole):
            return source
    return None


def unconnected_inputs(diagram: Diagram) -> list[str]:
    """Every input (element by element, by the names results use: an FMU's variable names) that
    nothing feeds."""
    fed = {destination for _, destination in diagram.connections}
    names = []
    for block in diagram.blocks.values():
        for port in block.input_ports.values():
            whole = f"{block.name}.{port.name}"
            if whole in fed:
                continue
            elements = [whole] if port.size == 1 else [f"{whole}[{i}]" for i in range(port.size)]
            labels = port.element_labels()
            names += [f"{block.name}.{labels[i]}" for i, name in enumerate(elements) if name not in fed]
    return names


def parameter_of(diagram: Diagram, name: str, default_block: str | None = None) -> tuple[Block, str]:
    """(block, parameter or FMI variable) that ``name`` names; ``CosimError`` listing the block's
    parameters when it names none."""
    block, rest = split_name(diagram, name, default_block)
    if rest in block.parameters or _fmu_parameter(block, rest):
        return block, rest
    if split_element(diagram.resolve(f"{block.name}.{rest}").partition(".")[2])[0] in block.output_ports:
        raise CosimError(
            f"'{name}' is an output of block '{block.name}': only inputs and parameters can be set "
            "(libcosim's output modifiers are not supported)"
        )
    raise CosimError(
        f"'{name}': block '{block.name}' has no input or parameter '{rest}' (its inputs: "
        f"{cut(', '.join(block.input_ports), 200) or 'none'}; its parameters: "
        f"{cut(', '.join(block.parameters), 300) or 'none'})"
    )


def _fmu_parameter(block: Block, variable: str) -> bool:
    """Whether ``variable`` is the FMI name of a parameter of an FMU block."""
    variables = getattr(block, "parameter_variables", None)
    return variables is not None and variable in variables()
