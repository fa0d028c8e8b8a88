"""Parameter declaration with a description and a range, for every node.

ROS enforces the numeric ranges of a descriptor itself when a parameter is set;
``choices`` (strings) are checked here, both at declaration (values given on the
command line or in YAML) and on later sets.
"""
from __future__ import annotations

from typing import Any, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node

from radarpose_ros.core.errors import RadarposeError


class ParameterError(RadarposeError, ValueError):
    """A parameter value outside its declared range or choices."""


class ParameterSet:
    """Declares a node's parameters and validates them; one instance per node."""

    def __init__(self, node: Node):
        self._node = node
        self._choices: dict[str, tuple[str, ...]] = {}
        self._frozen = False
        node.add_on_set_parameters_callback(self._on_set)
        node._radarpose_parameters = self  # ros.spin.run_nodes freezes it once the node is built

    def freeze(self) -> list[str]:
        """From now on refuse changes (`ros2 param set`): the node read its parameters when it started.
        Returns the names given to the node (parameter file, command line) that it does not declare."""
        self._frozen = True
        given = set(getattr(self._node, "_parameter_overrides", {}))
        declared = {name for name in getattr(self._node, "_parameters", {})}
        return sorted(given - declared)

    def set_read(self, name: str, value: Any) -> None:
        """Set a parameter to what the node really uses (the model file it loaded, say), before ``freeze``."""
        from rclpy.parameter import Parameter

        self._node.set_parameters([Parameter(name, value=value)])

    def declare(self, name: str, default: Any, description: str, *,
                range: tuple[float, float] | None = None, step: float = 0,
                choices: Sequence[str] | None = None, read_only: bool = False) -> Any:
        """Declare ``name`` and return its value (after overrides from YAML or the command line)."""
        descriptor = ParameterDescriptor(description=description, read_only=read_only)
        if range is not None:
            low, high = range
            if isinstance(default, bool):
                raise TypeError("a bool parameter has no range")
            if isinstance(default, int):
                descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=int(step))]
            else:
                descriptor.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high),
                                                                      step=float(step))]
            descriptor.additional_constraints = f"range [{low}, {high}]"
        if choices is not None:
            self._choices[name] = tuple(choices)
            descriptor.additional_constraints = "one of: " + ", ".join(choices)
        try:
            value = self._node.declare_parameter(name, default, descriptor).value
        except Exception as error:  # rclpy raises InvalidParameterValueException and friends
            raise ParameterError(f"parameter '{name}': {error}") from None
        self._check(name, value)
        return value

    def declare_stage(self, params) -> dict[str, Any]:
        """Declare every parameter of a pipeline stage (core.dsp.pipeline.Param rows); their values by name."""
        return {param.name: self.declare(param.name, param.default, param.description, range=param.range,
                                         choices=param.choices) for param in params}

    def _check(self, name: str, value: Any) -> None:
        if name in self._choices and value not in self._choices[name]:
            raise ParameterError(f"parameter '{name}' is '{value}'; it must be one of {list(self._choices[name])}")

    def _on_set(self, parameters) -> SetParametersResult:
        if self._frozen:
            names = ", ".join(p.name for p in parameters)
            return SetParametersResult(successful=False, reason=(
                f"{names}: this node reads its parameters when it starts; restart it with the new value "
                "(-p name:=value or its parameter file)"))
        for parameter in parameters:
            try:
                self._check(parameter.name, parameter.value)
            except ParameterError as error:
                return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)
