"""rclpy.node.Node on occugrid's in-process ROS 2 graph (occugrid.ros.graph_ros2).

Same names, signatures, exceptions and messages as rclpy's (Humble, facts berkeley-lab6-ros2.md
§2.1-2.3): the name `-r __node:=` gives, parameters declared from overrides or defaults with no
int-to-float promotion, overrides for names never declared ignored, `use_sim_time` declared on
every node, publishers and subscriptions with a QoSProfile or a depth, timers on bag time.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Sequence
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import CallbackGroup, MutuallyExclusiveCallbackGroup
from rclpy.clock import ROSClock
from rclpy.exceptions import (
    InvalidNodeNameException,
    InvalidParameterTypeException,
    InvalidParameterValueException,
    NotInitializedException,
    NoTypeSupportImportedException,
    ParameterAlreadyDeclaredException,
    ParameterImmutableException,
    ParameterNotDeclaredException,
    ParameterUninitializedException,
)
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from occugrid.msgs_ros2 import Ros2Message
from occugrid.ros import graph_ros2

_NODE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _validate_qos_or_depth_parameter(qos_or_depth: Any) -> QoSProfile:
    if isinstance(qos_or_depth, QoSProfile):
        return qos_or_depth
    if isinstance(qos_or_depth, int):
        if qos_or_depth < 0:
            msg = "history depth must be greater than or equal to zero"
            raise ValueError(msg)
        return QoSProfile(depth=qos_or_depth)
    msg = f"Expected QoSProfile or int, but received {type(qos_or_depth)!r}"
    raise TypeError(msg)


def _check_msg_type(msg_type: Any) -> None:
    if not (isinstance(msg_type, type) and issubclass(msg_type, Ros2Message)):
        raise NoTypeSupportImportedException


def _validate_node_name(name: str) -> None:
    if not name:
        raise InvalidNodeNameException(name, "node name must not be empty", 0)
    if _NODE_NAME.fullmatch(name) is None:
        if name[0].isdigit():
            raise InvalidNodeNameException(name, "node name must not start with a number", 0)
        bad = next(i for i, c in enumerate(name) if not (c.isalnum() or c == "_"))
        raise InvalidNodeNameException(
            name, "node name must not contain characters other than alphanumerics or '_'", bad
        )


class Node:
    """rclpy.node.Node."""

    PARAM_REL_TOL = 1e-6

    def __init__(  # rclpy's signature
        self,
        node_name: str,
        *,
        context: Any = None,
        cli_args: list[str] | None = None,
        namespace: str | None = None,
        use_global_arguments: bool = True,
        enable_rosout: bool = True,
        start_parameter_services: bool = True,
        parameter_overrides: list[Parameter] | None = None,
        allow_undeclared_parameters: bool = False,
        automatically_declare_parameters_from_overrides: bool = False,
    ) -> None:
        graph = graph_ros2.current()
        if not graph.initialized or graph.context_shut_down:
            msg = "cannot create node"
            raise NotInitializedException(msg)
        _validate_node_name(node_name)
        self._graph = graph
        args = graph_ros2.RosArgs()
        if use_global_arguments:
            args.remaps += graph.ros_args.remaps
            args.params += graph.ros_args.params
        if cli_args:
            local = graph_ros2.parse_ros_args(cli_args)
            args.remaps += local.remaps
            args.params += local.params
        name, ns = node_name, namespace or "/"
        for who, src, dst in args.remaps:
            if who in (None, node_name) and src == "__node":
                name = dst
            elif who in (None, node_name) and src == "__ns":
                ns = dst
        self._name = name
        self._namespace = "/" + ns.strip("/") if ns.strip("/") else "/"
        fq = self.get_fully_qualified_name()
        self._remaps = {
            self.resolve_topic_name(src, remap=False): self.resolve_topic_name(dst, remap=False)
            for who, src, dst in args.remaps
            if who in (None, node_name, name) and not src.startswith("__")
        }
        self._parameter_overrides: dict[str, Parameter] = {}
        for pname, value in graph_ros2.node_overrides(args.params, fq).items():
            self._parameter_overrides[pname] = Parameter(pname, value=value)
        for param in parameter_overrides or []:
            self._parameter_overrides[param.name] = param
        self._parameters: dict[str, Parameter] = {}
        self._descriptors: dict[str, ParameterDescriptor] = {}
        self._allow_undeclared_parameters = allow_undeclared_parameters
        self._on_set_parameters_callbacks: list[Callable[[list[Parameter]], Any]] = []
        self._logger = RcutilsLogger(fq.lstrip("/").replace("/", "."))
        self._clock = ROSClock()
        self.publishers: list[Publisher] = []
        self.subscriptions: list[Subscription] = []
        self.timers: list[Timer] = []
        self.default_callback_group = MutuallyExclusiveCallbackGroup()
        self.declare_parameter("use_sim_time", False)
        if automatically_declare_parameters_from_overrides:
            for pname, param in self._parameter_overrides.items():
                if pname not in self._parameters:
                    self.declare_parameter(pname, param.value)
        graph.nodes.append(self)

    # -- identity --------------------------------------------------------------------------------

    def get_name(self) -> str:
        return self._name

    def get_namespace(self) -> str:
        return self._namespace

    def get_fully_qualified_name(self) -> str:
        ns = self._namespace.rstrip("/")
        return f"{ns}/{self._name}"

    def get_logger(self) -> RcutilsLogger:
        return self._logger

    def get_clock(self) -> ROSClock:
        return self._clock

    @property
    def context(self) -> Any:
        return self._graph

    def resolve_topic_name(
        self, topic: str, *, only_expand: bool = False, remap: bool = True
    ) -> str:
        """rcl_expand_topic_name, then the node's remaps: '~/x' is the node's, 'x' in its
        namespace, '/x' as given."""
        if topic.startswith("~"):
            name = self.get_fully_qualified_name() + topic[1:]
        elif topic.startswith("/"):
            name = topic
        else:
            name = self._namespace.rstrip("/") + "/" + topic
        name = "/" + "/".join(p for p in name.split("/") if p)
        if remap and not only_expand:
            return self._remaps.get(name, name)
        return name

    # -- parameters ------------------------------------------------------------------------------

    def declare_parameter(
        self,
        name: str,
        value: Any = None,
        descriptor: ParameterDescriptor | None = None,
        ignore_override: bool = False,
    ) -> Parameter:
        """The declared parameter: the override's value if the launch gave one, else `value`;
        its type is the default's (InvalidParameterTypeException when the override's differs)."""
        args: tuple[Any, ...] = (name, value, descriptor or ParameterDescriptor())
        return self.declare_parameters("", [args], ignore_override)[0]

    def declare_parameters(
        self,
        namespace: str,
        parameters: Sequence[tuple[Any, ...]],
        ignore_override: bool = False,
    ) -> list[Parameter]:
        declared: list[Parameter] = []
        descriptors: dict[str, ParameterDescriptor] = {}
        for index, entry in enumerate(parameters):
            if not 1 <= len(entry) <= 3:
                msg = (
                    f"Invalid parameter tuple length at index {index} in parameters list: "
                    f"{entry}; expecting length between 1 and 3"
                )
                raise TypeError(msg)
            name = entry[0]
            second = entry[1] if len(entry) > 1 else None
            descriptor = entry[2] if len(entry) > 2 else ParameterDescriptor()
            if not isinstance(name, str):
                msg = f"First element {name} at index {index} in parameters list is not a str."
                raise TypeError(msg)
            if not isinstance(descriptor, ParameterDescriptor):
                msg = (
                    f"Third element {descriptor} at index {index} in parameters list is not a "
                    "rcl_interfaces.msg.ParameterDescriptor."
                )
                raise TypeError(msg)
            full_name = f"{namespace}.{name}" if namespace else name
            if not full_name:
                from rclpy.exceptions import InvalidParameterException  # noqa: PLC0415

                raise InvalidParameterException(full_name)
            value: Any = None
            if isinstance(second, Parameter.Type):
                if second is Parameter.Type.NOT_SET:
                    msg = (
                        f"Cannot declare parameter {{{full_name}}} as statically typed of type "
                        "NOT_SET"
                    )
                    raise ValueError(msg)
                if descriptor.dynamic_typing:
                    msg = (
                        f"When declaring parameter {{{full_name}}} passing a descriptor with "
                        "`dynamic_typing=True` is not allowed when the parameter type is provided"
                    )
                    raise ValueError(msg)
                descriptor.type = second.value
            elif second is not None:
                value = second
                if not descriptor.dynamic_typing:
                    descriptor.type = Parameter.Type.from_parameter_value(value).value
            else:
                warnings.warn(
                    f"when declaring parameter named '{full_name}', declaring a parameter only "
                    "providing its name is deprecated. You have to either:\n\t- Pass a name and a "
                    'default value different to "PARAMETER NOT SET" (and optionally a '
                    "descriptor).\n\t- Pass a name and a parameter type.\n\t- Pass a name and a "
                    "descriptor with `dynamic_typing=True",
                    UserWarning,
                    stacklevel=3,
                )
                descriptor.dynamic_typing = True
            if not ignore_override and full_name in self._parameter_overrides:
                value = self._parameter_overrides[full_name].value
            declared.append(Parameter(full_name, value=value))
            descriptors[full_name] = descriptor
        already = [p.name for p in declared if p.name in self._parameters]
        if already:
            raise ParameterAlreadyDeclaredException(already)
        for param in declared:
            reason = self._check(param, descriptors[param.name])
            if reason is not None:
                if reason.startswith("Wrong parameter type"):
                    expected = Parameter.Type(descriptors[param.name].type).name
                    raise InvalidParameterTypeException(param, expected)
                raise InvalidParameterValueException(param.name, param.value, reason)
        for param in declared:
            self._parameters[param.name] = param
            self._descriptors[param.name] = descriptors[param.name]
        return [self._parameters[p.name] for p in declared]

    @staticmethod
    def _check(param: Parameter, descriptor: ParameterDescriptor) -> str | None:
        """rclpy's _apply_descriptor: the reason the value does not fit, None when it does."""
        if descriptor.dynamic_typing or param.type_ is Parameter.Type.NOT_SET:
            return None
        if descriptor.type != param.type_.value:
            expected = Parameter.Type(descriptor.type)
            return f"Wrong parameter type, expected '{expected}' got '{param.type_}'"
        return None

    def undeclare_parameter(self, name: str) -> None:
        if not self.has_parameter(name):
            raise ParameterNotDeclaredException(name)
        if self._descriptors[name].read_only:
            raise ParameterImmutableException(name)
        del self._parameters[name], self._descriptors[name]

    def has_parameter(self, name: str) -> bool:
        return name in self._parameters

    def get_parameter(self, name: str) -> Parameter:
        if self.has_parameter(name):
            param = self._parameters[name]
            if param.type_ is not Parameter.Type.NOT_SET or self._descriptors[name].dynamic_typing:
                return param
            raise ParameterUninitializedException(name)
        if self._allow_undeclared_parameters:
            return Parameter(name, Parameter.Type.NOT_SET, None)
        raise ParameterNotDeclaredException(name)

    def get_parameters(self, names: list[str]) -> list[Parameter]:
        if not all(isinstance(name, str) for name in names):
            msg = "All names must be instances of type str"
            raise TypeError(msg)
        return [self.get_parameter(name) for name in names]

    def get_parameter_or(self, name: str, alternative_value: Any = None) -> Any:
        if alternative_value is None:
            alternative_value = Parameter(name, Parameter.Type.NOT_SET)
        param = self._parameters.get(name)
        if param is None or param.type_ is Parameter.Type.NOT_SET:
            return alternative_value
        return param

    def get_parameters_by_prefix(self, prefix: str) -> dict[str, Parameter]:
        if prefix:
            prefix += "."
        return {
            name[len(prefix) :]: param
            for name, param in self._parameters.items()
            if name.startswith(prefix)
        }

    def describe_parameter(self, name: str) -> ParameterDescriptor:
        if name not in self._descriptors:
            raise ParameterNotDeclaredException(name)
        return self._descriptors[name]

    def set_parameters(self, parameter_list: list[Parameter]) -> list[Any]:
        """Set declared parameters (ParameterNotDeclaredException for others); the results."""
        results = []
        for param in parameter_list:
            if param.name not in self._parameters:
                if not self._allow_undeclared_parameters:
                    raise ParameterNotDeclaredException(param.name)
                self._descriptors[param.name] = ParameterDescriptor(dynamic_typing=True)
            descriptor = self._descriptors[param.name]
            reason = (
                "Trying to set a read-only parameter: " + param.name
                if (descriptor.read_only)
                else self._check(param, descriptor)
            )
            for callback in self._on_set_parameters_callbacks:
                if reason is None:
                    outcome = callback([param])
                    if not outcome.successful:
                        reason = outcome.reason
            if reason is None:
                self._parameters[param.name] = param
                results.append(SetParametersResult(successful=True))
            else:
                results.append(SetParametersResult(successful=False, reason=reason))
        return results

    def add_on_set_parameters_callback(self, callback: Callable[[list[Parameter]], Any]) -> None:
        self._on_set_parameters_callbacks.insert(0, callback)

    def remove_on_set_parameters_callback(self, callback: Callable[[list[Parameter]], Any]) -> None:
        self._on_set_parameters_callbacks.remove(callback)

    # -- topics and timers -----------------------------------------------------------------------

    def create_publisher(
        self,
        msg_type: type,
        topic: str,
        qos_profile: QoSProfile | int,
        *,
        callback_group: CallbackGroup | None = None,
        event_callbacks: Any = None,
        qos_overriding_options: Any = None,
        publisher_class: type = Publisher,
    ) -> Publisher:
        qos = _validate_qos_or_depth_parameter(qos_profile)
        _check_msg_type(msg_type)
        publisher = publisher_class(msg_type, self.resolve_topic_name(topic), qos)
        self.publishers.append(publisher)
        return publisher

    def create_subscription(
        self,
        msg_type: type,
        topic: str,
        callback: Callable[[Any], Any],
        qos_profile: QoSProfile | int,
        *,
        callback_group: CallbackGroup | None = None,
        event_callbacks: Any = None,
        qos_overriding_options: Any = None,
        raw: bool = False,
    ) -> Subscription:
        qos = _validate_qos_or_depth_parameter(qos_profile)
        _check_msg_type(msg_type)
        subscription = Subscription(msg_type, self.resolve_topic_name(topic), callback, qos)
        self.subscriptions.append(subscription)
        return subscription

    def create_timer(
        self,
        timer_period_sec: float,
        callback: Callable[[], Any],
        callback_group: CallbackGroup | None = None,
        clock: Any = None,
    ) -> Timer:
        timer = Timer(callback, int(float(timer_period_sec) * 1000 * 1000 * 1000))
        self.timers.append(timer)
        return timer

    def destroy_publisher(self, publisher: Publisher) -> bool:
        if publisher in self.publishers:
            self.publishers.remove(publisher)
            publisher.destroy()
            return True
        return False

    def destroy_subscription(self, subscription: Subscription) -> bool:
        if subscription in self.subscriptions:
            self.subscriptions.remove(subscription)
            subscription.destroy()
            return True
        return False

    def destroy_timer(self, timer: Timer) -> bool:
        if timer in self.timers:
            self.timers.remove(timer)
            timer.destroy()
            return True
        return False

    def destroy_node(self) -> None:
        """Destroy the node's publishers, subscriptions and timers."""
        for entity in (*self.publishers, *self.subscriptions, *self.timers):
            entity.destroy()
        self.publishers.clear()
        self.subscriptions.clear()
        self.timers.clear()

    def count_publishers(self, topic_name: str) -> int:
        return self._graph.num_publishers(self.resolve_topic_name(topic_name))

    def count_subscribers(self, topic_name: str) -> int:
        return self._graph.num_subscribers(self.resolve_topic_name(topic_name))

    def get_topic_names_and_types(self, no_demangle: bool = False) -> list[tuple[str, list[str]]]:
        types = self._graph.topic_types
        return [(t, [types[t].replace("/", "/msg/", 1)]) for t in sorted(types)]
