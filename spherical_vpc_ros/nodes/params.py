"""Parameter schemas: one declaration per parameter with description, range and read-only flag.

A small equivalent of PickNik's generate_parameter_library: each node lists
:class:`ParamSpec` entries; :func:`declare_parameters` declares them with
``ParameterDescriptor`` / ``FloatingPointRange`` / ``IntegerRange`` (``step = 0`` for
continuous values), and :func:`install_validator` refuses a change, with a reason a person
can act on, when the core's own validation (or a cross-field check) rejects the new values.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from spherical_vpc_ros.core.parameter_values import (  # ROS-free, re-exported
    dataclass_from_values as dataclass_from_values,
)


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (its type is the parameter's), unit, description, range."""

    name: str
    default: Any
    description: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    read_only: bool = False

    @property
    def type(self) -> int:
        """The ROS parameter type of the default."""
        d = self.default
        if isinstance(d, bool):
            return ParameterType.PARAMETER_BOOL
        if isinstance(d, int):
            return ParameterType.PARAMETER_INTEGER
        if isinstance(d, float):
            return ParameterType.PARAMETER_DOUBLE
        if isinstance(d, str):
            return ParameterType.PARAMETER_STRING
        if isinstance(d, (list, tuple)) and d and all(isinstance(v, str) for v in d):
            return ParameterType.PARAMETER_STRING_ARRAY
        if isinstance(d, (list, tuple)):
            return ParameterType.PARAMETER_DOUBLE_ARRAY
        raise TypeError(f"unsupported default for {self.name}: {d!r}")

    def descriptor(self) -> ParameterDescriptor:
        """The rcl_interfaces descriptor, with range where one is set."""
        unit = f" [{self.unit}]" if self.unit else ""
        descriptor = ParameterDescriptor(
            name=self.name,
            type=self.type,
            description=self.description + unit,
            read_only=self.read_only,
        )
        if self.minimum is not None and self.maximum is not None:
            if self.type == ParameterType.PARAMETER_DOUBLE:
                descriptor.floating_point_range = [
                    FloatingPointRange(
                        from_value=float(self.minimum), to_value=float(self.maximum), step=0.0
                    )
                ]
            elif self.type == ParameterType.PARAMETER_INTEGER:
                descriptor.integer_range = [
                    IntegerRange(from_value=int(self.minimum), to_value=int(self.maximum), step=1)
                ]
        return descriptor


def _ros_value(spec: ParamSpec) -> Any:
    if spec.type == ParameterType.PARAMETER_STRING_ARRAY:
        return [str(v) for v in spec.default]
    if isinstance(spec.default, tuple):
        return [float(v) for v in spec.default]
    return spec.default


def declare_parameters(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare every parameter of ``specs`` and return their current values by name."""
    for spec in specs:
        node.declare_parameter(spec.name, _ros_value(spec), spec.descriptor())
    return {spec.name: node.get_parameter(spec.name).value for spec in specs}


def install_validator(
    node: Node,
    specs: Sequence[ParamSpec],
    validate: Callable[[dict[str, Any]], str | None],
    apply: Callable[[dict[str, Any]], None],
) -> None:
    """Validate every change across fields; apply it only when ``validate`` returns None.

    ``validate`` receives the complete would-be parameter set and returns a refusal
    reason or None. rclpy itself enforces ranges and read-only flags before this runs.
    """
    names = {spec.name for spec in specs}

    def callback(parameters: list[Parameter]) -> SetParametersResult:
        current = {name: node.get_parameter(name).value for name in names}
        for p in parameters:
            if p.name in names:
                current[p.name] = p.value
        reason = validate(current)
        if reason is not None:
            node.get_logger().warning(f"parameter change refused: {reason}")
            return SetParametersResult(successful=False, reason=reason)
        apply(current)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


def nested(values: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """{'a.b': 1} → {'a': {'b': 1}} (for settings built from dotted parameter names)."""
    out: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        section, _, name = key.partition(".")
        out.setdefault(section, {})[name] = value
    return out


Doc = tuple[str, str, float | None, float | None]  # unit, description, minimum, maximum


def dataclass_specs(
    instance: Any,
    docs: dict[str, Doc],
    *,
    prefix: str = "",
    skip: tuple[str, ...] = (),
    read_only: Collection[str] = (),
) -> list[ParamSpec]:
    """One :class:`ParamSpec` per field of a settings dataclass, documented by ``docs``
    (keyed by field name); ``read_only`` holds full (prefixed) parameter names."""
    from dataclasses import fields

    specs = []
    for f in fields(instance):
        if f.name in skip:
            continue
        unit, text, lo, hi = docs[f.name]
        name = f"{prefix}{f.name}"
        specs.append(
            ParamSpec(name, getattr(instance, f.name), text, unit, lo, hi, name in read_only)
        )
    return specs


def validator_for(cls: type, *, prefix: str = "") -> Callable[[dict[str, Any]], str | None]:
    """A ``validate`` for :func:`install_validator` that builds ``cls`` and reports why not."""
    from spherical_vpc_ros.core.errors import ConfigError

    def validate(values: dict[str, Any]) -> str | None:
        try:
            dataclass_from_values(cls, values, prefix=prefix)
        except (ConfigError, TypeError, ValueError) as error:
            return str(error)
        return None

    return validate


def declare_settings(
    node: Node, specs: Sequence[ParamSpec], cls: type, prefix: str, apply: Callable[[Any], None]
) -> Any:
    """Declare a settings dataclass's parameters, build it, and keep it in sync.

    Raises ``ValueError`` (the node refuses to start) if the initial values are invalid;
    later changes are refused with the reason, or handed to ``apply`` as a new settings
    object.
    """
    values = declare_parameters(node, specs)
    validate = validator_for(cls, prefix=prefix)
    reason = validate(values)
    if reason is not None:
        raise ValueError(f"invalid parameters: {reason}")
    install_validator(
        node, specs, validate, lambda v: apply(dataclass_from_values(cls, v, prefix=prefix))
    )
    return dataclass_from_values(cls, values, prefix=prefix)
