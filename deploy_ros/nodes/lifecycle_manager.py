"""Lifecycle manager node: brings the managed nodes up in order and is ACTIVE only while all are."""
from __future__ import annotations

import functools
import struct
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import Log
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from deploy_ros.model import topics
from deploy_ros.model.timebase import sec_nanosec
from deploy_ros.nodes.common import (
    ManagedNode, NodeClock, Parameter, TransitionCallbackReturn, declare, finite_positive, string_list, value)
from deploy_ros.nodes.node_main import run_node
from deploy_ros.nodes.qos import topic_qos

ROSOUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""/rosout as rcl publishes it (transient_local): a late subscription still gets a node's last logs."""
LOG_ERROR = 40  # rcl_interfaces/Log ERROR
REASON_WAIT_S = 1.0
"""How long a failed configure's own logged reason is waited for on /rosout."""


class LifecycleManagerNode(ManagedNode):
    """Brings the managed nodes up in the order of node_names through their standard lifecycle
    services (configure, then activate), and is ACTIVE only while every one of them is ACTIVE:
    /<this node>/get_state (lifecycle_msgs/GetState) is the one readiness question of the system.

    On activation it asks each node's /<node>/get_state and calls /<node>/change_state
    (configure if UNCONFIGURED, then activate if INACTIVE), in order; the first node that fails
    (no service within transition_timeout_s, a transition refused, a state it cannot leave)
    ends the activation with FAILURE and the reason, naming the node and, for a refused
    configure, the node's own logged reason. The nodes already brought up are left ACTIVE: the
    manager never takes a node down (a node that stops would stop its own safing, e.g. the
    sequencer's hold or the actuators' status). While ACTIVE it asks every node's get_state each
    check_period_s, all at once and without waiting (the answers come as they come); a node that
    answers not ACTIVE, or has not answered ACTIVE for check_timeout_s, takes the manager out of
    ACTIVE (deactivate), with the reason. With autostart it
    configures and activates itself at start and, whenever it is not ACTIVE, tries again every
    retry_period_s (a node restarted by its supervisor comes up UNCONFIGURED and is brought up).

    Services:
        /<node>/change_state (lifecycle_msgs/ChangeState), /<node>/get_state
            (lifecycle_msgs/GetState) of every managed node (clients); its own lifecycle services.
    Subscribes:
        /rosout (rcl_interfaces/Log), only after a refused configure: the node's logged reason.
    Publishes:
        /diagnostics (diagnostic_msgs/DiagnosticArray) after every bring-up attempt and check:
            one status per managed node (its state, or why it is not ACTIVE) and one of the manager
            (serialized again only when a status changes, else restamped).
    Parameters:
        node_names (string[], unset): the managed nodes, in bring-up order (configure: not empty).
        autostart (bool, false): bring the nodes up at start, and again whenever not ACTIVE.
        transition_timeout_s (double, 30.0): how long a node's lifecycle service may take to be
            found and to answer (a configure reads files).
        check_period_s (double, 1.0): how often each node's state is asked while ACTIVE.
        check_timeout_s (double, 2.0): a node whose get_state is not answered within this while
            ACTIVE is lost (a killed process's service stays discovered for a while).
        retry_period_s (double, 2.0): with autostart, how often a bring-up is tried again.
    The bring-up's calls go through a client node of its own, spun while a call waits, so that
    they can be made from inside a callback; the manager's own get_state is answered once a
    bring-up is over. The checks are the manager node's own requests, answered on its executor.
    """

    def __init__(self):
        super().__init__("lifecycle_manager")
        declare(self, "node_names", Parameter.Type.STRING_ARRAY, "managed nodes, in bring-up order")
        declare(self, "autostart", False, "bring the nodes up at start, and again whenever not ACTIVE", read_only=True)
        declare(self, "transition_timeout_s", 30.0, "a node's lifecycle service found and answered within, s")
        declare(self, "check_period_s", 1.0, "how often each node's state is asked while ACTIVE, s")
        declare(self, "check_timeout_s", 2.0, "a node whose get_state is not answered within this is lost, s")
        declare(self, "retry_period_s", 2.0, "with autostart, how often a bring-up is tried again, s")
        self._time = NodeClock(self)
        self._client_node = rclpy.create_node(f"{self.get_name()}_client", context=self.context,
                                              use_global_arguments=False,  # not this node's __node:= remap
                                              start_parameter_services=False)
        self._client_executor = SingleThreadedExecutor(context=self.context)
        self._client_executor.add_node(self._client_node)
        self._names: list[str] = []
        self._states: dict[str, str] = {}  # node: its state label, or why it is not ACTIVE
        self._reason = "not configured"
        self._diagnostics: tuple | None = None  # (what they say, serialized)
        if value(self, "autostart"):  # read here: it decides whether this node configures itself
            self._retry = self._time.create_timer(0.01, self._autostart)

    def configure(self) -> None:
        names = string_list(value(self, "node_names"))
        if not names:
            raise ValueError("parameter node_names is empty: no node to manage")
        if len(set(names)) != len(names):
            raise ValueError(f"parameter node_names lists a node twice: {names}")
        self._names = names
        self._timeout_s = finite_positive("transition_timeout_s", value(self, "transition_timeout_s"))
        self._check_timeout_s = finite_positive("check_timeout_s", value(self, "check_timeout_s"))
        check_period = finite_positive("check_period_s", value(self, "check_period_s"))
        finite_positive("retry_period_s", value(self, "retry_period_s"))
        self._change = {name: self._client_node.create_client(ChangeState, f"/{name}/change_state") for name in names}
        self._get = {name: self._client_node.create_client(GetState, f"/{name}/get_state") for name in names}
        self._watch = {name: self.create_client(GetState, f"/{name}/get_state") for name in names}
        self._asked: dict = {}  # node: its get_state request not answered yet
        self._active_at: dict[str, float] = {}  # node: when (steady) it last answered ACTIVE
        self._states = {name: "not brought up yet" for name in names}
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name,
                                                      topic_qos(topics.DIAGNOSTICS))
        self._time.create_timer(check_period, self._check)
        self._reason = "not active"

    def release(self) -> None:
        for client in [*self._change.values(), *self._get.values()]:
            self._client_node.destroy_client(client)

    def on_activate(self, state) -> TransitionCallbackReturn:
        problem = self._bring_up()
        if problem is not None and problem != self._reason:  # a retry that fails alike is not logged again
            self.get_logger().error(f"not active: {problem}")
        self._reason = problem or ""
        self._publish_diagnostics()
        if problem is not None:
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info(f"active: {', '.join(self._names)} ACTIVE")
        self._active_at = dict.fromkeys(self._names, self._time.steady())  # each just said so
        return super().on_activate(state)

    def destroy_node(self):
        result = super().destroy_node()
        self._client_executor.shutdown()
        self._client_node.destroy_node()
        return result

    # ------------------------------------------------------------ lifecycle calls

    def _call(self, client, request, timeout_s: float, resend_s: float | None = None):
        """The response of a service of a managed node, or None after timeout_s. With resend_s the
        request (an idempotent one) is sent again every resend_s: one sent while a restarted node's
        new server had not matched yet is lost, and a killed one's still looks ready for a while.
        None at once when the process is shutting down (its context no longer ok)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and self.context.ok():
            if not client.service_is_ready():
                self._client_executor.spin_once(timeout_sec=0.05)
                continue
            future = client.call_async(request)
            wait_s = deadline - time.monotonic() if resend_s is None else min(resend_s, deadline - time.monotonic())
            self._client_executor.spin_until_future_complete(future, timeout_sec=max(0.0, wait_s))
            if future.done():
                return future.result()
            client.remove_pending_request(future)
        return None

    def _state_of(self, name: str, timeout_s: float) -> State | None:
        response = self._call(self._get[name], GetState.Request(), timeout_s, resend_s=self._check_timeout_s)
        return None if response is None else response.current_state

    def _bring_up(self) -> str | None:
        """Every node configured and activated, in order; None, or why not (naming the node)."""
        for name in self._names:
            for _ in range(3):  # at most configure, activate, and see it ACTIVE
                state = self._state_of(name, self._timeout_s)
                if state is None:
                    return self._note(name, f"no answer from /{name}/get_state within {self._timeout_s:g} s")
                self._states[name] = state.label
                if state.id == State.PRIMARY_STATE_ACTIVE:
                    break
                transition = {State.PRIMARY_STATE_UNCONFIGURED: Transition(id=Transition.TRANSITION_CONFIGURE,
                                                                           label="configure"),
                              State.PRIMARY_STATE_INACTIVE: Transition(id=Transition.TRANSITION_ACTIVATE,
                                                                       label="activate")}.get(state.id)
                if transition is None:
                    return self._note(name, f"in state {state.label}, which the manager cannot bring up")
                since = self.get_clock().now()
                response = self._call(self._change[name], ChangeState.Request(transition=transition), self._timeout_s)
                if response is None:
                    return self._note(name, f"{transition.label}: no answer within {self._timeout_s:g} s")
                if not response.success:
                    return self._note(name, self._logged_error(name, since)
                                      or f"{transition.label} failed (see its log)")
            else:
                return self._note(name, "not ACTIVE after configure and activate")
            self._states[name] = "active"
        return None

    def _note(self, name: str, reason: str) -> str:
        self._states[name] = reason
        return f"{name}: {reason}"

    def _logged_error(self, name: str, since) -> str:
        """The node's newest error logged since `since`, from /rosout (transient_local); "" if none came."""
        errors = []
        stamp = since.nanoseconds

        def on_log(log: Log) -> None:
            logged = log.stamp.sec * 10**9 + log.stamp.nanosec
            if log.name == name and log.level >= LOG_ERROR and logged >= stamp:
                errors.append(log.msg)

        subscription = self._client_node.create_subscription(Log, "/rosout", on_log, ROSOUT_QOS)
        try:
            deadline = time.monotonic() + REASON_WAIT_S
            while not errors and time.monotonic() < deadline:
                self._client_executor.spin_once(timeout_sec=0.05)
        finally:
            self._client_node.destroy_subscription(subscription)
        return errors[-1] if errors else ""

    # ------------------------------------------------------------ after bring-up

    def _autostart(self) -> None:
        """Configure, then activate this manager (and so the nodes) when it is not ACTIVE (not while
        the process shuts down)."""
        if not self.context.ok():
            return
        self._retry.timer_period_ns = int(value(self, "retry_period_s") * 1e9)
        state = self._state_machine.current_state[0]
        if state == State.PRIMARY_STATE_UNCONFIGURED:
            self.trigger_configure()
            state = self._state_machine.current_state[0]
        if state == State.PRIMARY_STATE_INACTIVE:
            self.trigger_activate()

    def _check(self) -> None:
        """Every node still ACTIVE and answering, else this manager leaves ACTIVE with the reason;
        then the next round of questions. Nothing while the process shuts down: its nodes going
        quiet then is no loss."""
        if not self.context.ok():
            return
        now, lost = self._time.steady(), None
        for name in self._names:
            if now - self._active_at[name] > self._check_timeout_s:
                self._states[name] = "no answer to get_state"
            if lost is None and self._states[name] != "active":
                lost = f"{name}: {self._states[name]}"
        if lost is None:
            self._publish_diagnostics()
            for name, client in self._watch.items():
                self._ask(name, client)
            return
        self._reason = f"{lost} (was active)"
        self.get_logger().error(f"leaving ACTIVE: {self._reason}")
        try:
            self.trigger_deactivate()
        except RuntimeError:  # the process began shutting down meanwhile: there is nothing left to report to
            if self.context.ok():
                raise
            return
        self._publish_diagnostics()

    def _ask(self, name: str, client) -> None:
        """Ask `name` its state; a question still unanswered is dropped (one to a killed process's
        server, which stays discovered for a while, is never answered)."""
        pending = self._asked.pop(name, None)
        if pending is not None and not pending.done():
            client.remove_pending_request(pending)
        future = self._asked[name] = client.call_async(GetState.Request())
        future.add_done_callback(functools.partial(self._on_state, name))

    def _on_state(self, name: str, future) -> None:
        if future.cancelled() or future.exception() is not None:
            return
        state = future.result().current_state
        self._states[name] = state.label
        if state.id == State.PRIMARY_STATE_ACTIVE:
            self._active_at[name] = self._time.steady()

    def _publish_diagnostics(self) -> None:
        """The statuses, serialized again only when one changed; restamped every time."""
        said = (self._reason, tuple(self._states.items()))
        if self._diagnostics is None or self._diagnostics[0] != said:
            ok, error = DiagnosticStatus.OK, DiagnosticStatus.ERROR
            array = DiagnosticArray()
            array.status = [DiagnosticStatus(level=ok if not self._reason else error, name=self.get_name(),
                                             message=self._reason or "every managed node ACTIVE",
                                             values=[KeyValue(key="nodes", value=",".join(self._names))])]
            array.status += [DiagnosticStatus(level=ok if label == "active" else error,
                                              name=f"{self.get_name()}: {name}", message=label,
                                              values=[KeyValue(key="state", value=label)])
                             for name, label in self._states.items()]
            self._diagnostics = (said, bytearray(serialize_message(array)))
        serialized = self._diagnostics[1]
        struct.pack_into("<iI", serialized, 4, *sec_nanosec(self._time.stamp()))  # header.stamp
        self._diagnostics_pub.publish(bytes(serialized))


def manager_command(python: str, *nodes: str, name: str = "lifecycle_manager", **parameters) -> list[str]:
    """The command line of a manager process bringing `nodes` up at start (autostart), for a tool
    or test that starts nodes by themselves; `parameters`: more of its parameters."""
    values = {"node_names": "[" + ",".join(nodes) + "]", "autostart": "true", **parameters}
    command = [python, "-m", __name__, "--ros-args", "-r", f"__node:={name}"]
    for key, setting in values.items():
        command += ["-p", f"{key}:={setting}"]
    return command


def main(args=None):
    run_node(LifecycleManagerNode, args)


if __name__ == "__main__":
    main()
