"""Helpers shared by the node shells: the managed-node pattern (ManagedNode), declared
parameters, the two clock readings, id lists, the keystore, durable state files and the report
of refused inputs.

Process start and shutdown are deploy_ros.nodes.node_main's `run_node`; message translation of
the sequencing and mock-hardware dataclasses is deploy_ros.nodes.sequencing_msgs.
"""
from __future__ import annotations

import inspect
import math
import time
import traceback
from collections import Counter
from pathlib import Path

from deploy_ros_msgs.msg import InputRejection
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter

from deploy_ros.model import topics
from deploy_ros.model.durable import StateFile
from deploy_ros.model.timebase import Now, nanoseconds_to_seconds
from deploy_ros.model.validation import is_finite_number
from deploy_ros.nodes.qos import create_topic_publisher
from deploy_ros.security.keys import KeyFileError, Keystore

def declare(node, name: str, default, description: str, read_only: bool = False) -> None:
    """Declare one parameter with its default (or a Parameter.Type: no default) and description:
    the one way every node declares its parameters, in its __init__ (read in configure)."""
    node.declare_parameter(name, default, ParameterDescriptor(description=description, read_only=read_only))


def value(node, name: str):
    """A declared parameter's value now (None for a typed parameter left unset)."""
    try:
        return node.get_parameter(name).value
    except ParameterUninitializedException:
        return None


class ManagedNode(LifecycleNode):
    """A lifecycle node (rclpy.lifecycle) with the one pattern of every deploy_ros node.

    __init__ declares the parameters (declare()). on_configure runs `configure()`, which reads
    and checks them, reads its files and creates the node's entities; a ValueError or OSError
    there is FAILURE with the reason logged, and whatever it had created is destroyed again.
    Timers run, subscriptions deliver and the publishers of create_topic_publisher publish only
    while ACTIVE (`activate()` / `deactivate()`: a node's own extras); cleanup, shutdown and
    destroy_node call `release()` (files, journals) and destroy every entity configure created.
    Services and action servers answer from configure on.
    """

    def __init__(self, name: str):
        self.active = False
        self._made: list = []  # entities created by configure(), destroyed by _release()
        self._parameter_callbacks: list = []
        super().__init__(name)

    def configure(self) -> None:
        """Read and check the parameters and files, build the cores, create the entities."""
        raise NotImplementedError

    def activate(self) -> None:
        """What the node starts on activation beyond its timers (default: nothing)."""

    def deactivate(self) -> None:
        """What the node stops on deactivation beyond its timers (default: nothing)."""

    def release(self) -> None:
        """Close what configure() opened beyond its entities (default: nothing)."""

    def watch_parameters(self, callback) -> None:
        """An on-set-parameters callback for as long as the node stays configured."""
        self.add_on_set_parameters_callback(callback)
        self._parameter_callbacks.append(callback)

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        """A subscription whose callback runs only while ACTIVE (messages before are dropped)."""
        return super().create_subscription(msg_type, topic, self._while_active(callback), qos_profile, **kwargs)

    def _while_active(self, callback):
        """`callback`, run only while ACTIVE, with the arity rclpy reads from it (message, info)."""
        try:
            inspect.signature(callback).bind(object())
        except TypeError:
            return lambda message, info: callback(message, info) if self.active else None
        return lambda message: callback(message) if self.active else None

    def _entities(self) -> list:
        return [*self.publishers, *self.subscriptions, *self.clients, *self.services, *self.timers, *self.guards,
                *self.waitables]

    def _hook(self, hook) -> None:
        """Run a hook; an unexpected error is logged with its traceback (rclpy would only turn it
        into an ERROR transition, silently) and raised."""
        try:
            hook()
        except (ValueError, OSError):
            raise
        except Exception:
            self.get_logger().error(f"{hook.__name__}: {traceback.format_exc()}")
            raise

    def on_configure(self, state) -> TransitionCallbackReturn:
        before = {id(entity) for entity in self._entities()}
        try:
            self._hook(self.configure)
        except (ValueError, OSError) as error:
            self.get_logger().error(f"configure failed: {error}")
            self._made = [entity for entity in self._entities() if id(entity) not in before]
            self._release()
            return TransitionCallbackReturn.FAILURE
        self._made = [entity for entity in self._entities() if id(entity) not in before]
        for timer in self._timers_made():
            timer.cancel()
        return super().on_configure(state)

    def on_activate(self, state) -> TransitionCallbackReturn:
        result = super().on_activate(state)  # the lifecycle publishers first: activate() may publish
        self.active = True
        for timer in self._timers_made():
            timer.reset()
        self._hook(self.activate)
        return result

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._stop()
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._release()
        return super().on_cleanup(state)

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._stop()
        self._release()
        return super().on_shutdown(state)

    def on_error(self, state) -> TransitionCallbackReturn:
        self._stop()
        self._release()
        return super().on_error(state)

    def destroy_node(self):
        self._stop()
        self._release()
        return super().destroy_node()

    def _timers_made(self) -> list:
        timers = {id(timer) for timer in self.timers}
        return [entity for entity in self._made if id(entity) in timers]

    def _stop(self) -> None:
        if self.active:
            self.active = False
            self._hook(self.deactivate)
            for timer in self._timers_made():
                timer.cancel()

    def _release(self) -> None:
        if not self._made and not self._parameter_callbacks:
            return
        self._hook(self.release)
        for callback in self._parameter_callbacks:
            self.remove_on_set_parameters_callback(callback)
        self._parameter_callbacks = []
        made, self._made = self._made, []
        for kind, destroy in ((self.publishers, self.destroy_publisher),
                              (self.subscriptions, self.destroy_subscription), (self.clients, self.destroy_client),
                              (self.services, self.destroy_service), (self.timers, self.destroy_timer),
                              (self.guards, self.destroy_guard_condition)):
            mine = {id(entity) for entity in made}
            for entity in [e for e in kind if id(e) in mine]:
                destroy(entity)
        waitables = {id(entity) for entity in self.waitables}
        for entity in made:
            if id(entity) in waitables:
                entity.destroy()


def string_list(value) -> list[str]:
    """Actuator ids from a parameter: a list of strings or one comma-separated string ("" = none)."""
    if value is None:
        return []
    items = value.split(",") if isinstance(value, str) else list(value)
    return [item.strip() for item in items if item.strip()]


def finite_positive(name: str, value: float, allow_zero: bool = False) -> float:
    """The value as a float, or ValueError naming the parameter."""
    ok = is_finite_number(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"parameter {name} = {value!r} must be a finite number {'>=' if allow_zero else '>'} 0")
    return float(value)


def declare_key_dir(node) -> None:
    """Declare the read-only `key_dir` parameter (the keystore; "" = authentication off)."""
    declare(node, "key_dir", "", "keystore directory (public keys, this node's private keys); "
            "empty = authentication off", read_only=True)


def load_keystore(node, principals: tuple[str, ...] = ()) -> Keystore | None:
    """The keystore of the `key_dir` parameter (None when ""), with the private keys of
    `principals` checked loadable now; ValueError with the reason."""
    path = value(node, "key_dir")
    if not path:
        return None
    try:
        keystore = Keystore.load(path)
        for principal in principals:
            keystore.private_key(principal)
    except KeyFileError as error:
        raise ValueError(f"parameter key_dir: {error}") from None
    return keystore


def state_file(directory: str, name: str) -> StateFile | None:
    """The state file `name`.json in the `state_dir` parameter's directory ("" = not kept)."""
    return StateFile(Path(directory) / f"{name}.json") if directory else None


class InputRejections:
    """Reports refused inputs without letting a flood of bad input become a flood of reports: an
    InputRejection on /deploy/input_rejections for each, up to `burst` at once and `rate_hz` on
    average per interface (a token bucket; the ones over it are counted in the next report's
    rejected_count), and a warning in the log at most once per interface every log_period_s."""

    def __init__(self, node, log_period_s: float = 2.0, rate_hz: float = 20.0, burst: int = 20):
        self._node = node
        self._publisher = create_topic_publisher(node, InputRejection, topics.INPUT_REJECTIONS)
        self._log_period_s, self._rate_hz, self._burst = log_period_s, rate_hz, burst
        self._count = 0
        self._logged_at: dict[str, float] = {}
        self._unlogged: Counter = Counter()
        self._tokens: dict[str, tuple[float, float]] = {}  # interface: (tokens, when counted)

    def reject(self, interface: str, reason: str) -> None:
        """Report one input refused on `interface` (topic, service or action name) and why."""
        self._count += 1
        now = time.monotonic()
        tokens, counted_at = self._tokens.get(interface, (self._burst, now))
        tokens = min(self._burst, tokens + (now - counted_at) * self._rate_hz)
        if tokens >= 1.0:
            self._tokens[interface] = (tokens - 1.0, now)
            message = InputRejection(node=self._node.get_fully_qualified_name(), interface=interface, reason=reason,
                                     rejected_count=self._count)
            message.stamp = self._node.get_clock().now().to_msg()
            self._publisher.publish(message)
        else:
            self._tokens[interface] = (tokens, now)
        if now - self._logged_at.get(interface, -math.inf) < self._log_period_s:
            self._unlogged[interface] += 1
            return
        self._logged_at[interface] = now
        unlogged = self._unlogged.pop(interface, 0)
        self._node.get_logger().warn(f"input on {interface} rejected: {reason}"
                                     + (f" (and {unlogged} more since the last report)" if unlogged else ""))


CLOCK_OFFSET_PARAMETER = "test_clock_offset_s"
"""TEST ONLY: NodeClock's offset of the node's ROS clock, s."""


class NodeClock:
    """A node's two time bases (deploy_ros.model.timebase): `now()` is the Now the cores take.

    stamp: the node's ROS clock as read (system time, or /clock with use_sim_time). Never held
    or corrected: a stepped clock must show in this node's stamps, so that the others refuse
    them (future or stale) instead of this node hiding the step.

    steady: CLOCK_MONOTONIC (rclpy's STEADY_TIME), which a wall-clock step does not move. With
    use_sim_time the simulated clock instead, held at its last reading should it go back (a
    simulator reset): simulated time is then the time base of everything, so a paused
    simulation pauses the timeouts as it pauses the timers. Chosen at start (use_sim_time as
    the node was started with).

    `create_timer`: a timer on the steady base. A timer on the ROS clock, which rclpy uses by
    default, stops firing after a backward step of the system clock until the clock has caught
    up with the timer's next call time (rcl computes it on that clock; seen with libfaketime in
    test_system_clock_jump.py): after a 1 h step the sequencer would not tick for an hour.

    TEST ONLY: parameter CLOCK_OFFSET_PARAMETER (double, 0.0, read-only) is added to every stamp
    reading: the node then stamps and judges stamps as a host whose clock is that far ahead
    would. Network namespaces on one machine share one clock; the multi-host test gives one
    host an offset this way. A node with a non-zero offset warns at start; 0 on a real system.
    """

    def __init__(self, node):
        self._node = node
        self.sim_time = bool(node.get_parameter("use_sim_time").value)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._last_sim = -math.inf
        if not node.has_parameter(CLOCK_OFFSET_PARAMETER):
            declare(node, CLOCK_OFFSET_PARAMETER, 0.0, "TEST ONLY: s added to this node's ROS clock (a host "
                    "clock offset for a test of several hosts on one machine); 0 on a real system", read_only=True)
        self.offset_s = value(node, CLOCK_OFFSET_PARAMETER)
        if not is_finite_number(self.offset_s):
            raise ValueError(f"parameter {CLOCK_OFFSET_PARAMETER} = {self.offset_s!r} must be finite")
        if self.offset_s:
            node.get_logger().warn(f"TEST ONLY: this node's ROS clock reads {self.offset_s:+.3f} s off the "
                                   f"system clock ({CLOCK_OFFSET_PARAMETER})")

    def stamp(self) -> float:
        """The ROS clock, s: stamps out, and what stamps in are compared to."""
        return nanoseconds_to_seconds(self._node.get_clock().now().nanoseconds) + self.offset_s

    def steady(self) -> float:
        """The steady clock, s: timeouts, deadlines, windows, liveness."""
        if self.sim_time:
            self._last_sim = max(self._last_sim, self.stamp())
            return self._last_sim
        return nanoseconds_to_seconds(self._steady.now().nanoseconds)

    def now(self) -> Now:
        return Now(steady=self.steady(), stamp=self.stamp())

    def create_timer(self, period_s: float, callback, callback_group=None):
        """A timer of the node that runs on the steady base (the ROS clock under sim time)."""
        return self._node.create_timer(period_s, callback, callback_group=callback_group,
                                       clock=None if self.sim_time else self._steady)


__all__ = ["InputRejections", "ManagedNode", "NodeClock", "Parameter", "TransitionCallbackReturn", "declare",
           "declare_key_dir", "finite_positive", "load_keystore", "state_file", "string_list", "value"]
