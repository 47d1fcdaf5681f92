"""Plumbing shared by the nodes: typed-config parameters, input monitors, diagnostics, main().

Parameters. A node declares `config_file` (read-only: the controller YAML, '' = the built-in
defaults, which config/controller.yaml mirrors) and, for the config sections it uses, one ROS
parameter per field of the typed `ControllerConfig`, named `controller.<section>.<field>`,
whose default is the file's value and whose descriptor carries the field's doc, unit and
range. Overrides (params file, `-p`) win over the file. The typed config is then built and
validated by the core (`coni_tracker.params`); `set_parameters` on a `controller.*` parameter
is validated the same way, and refused with a reason that names the parameter.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import os
import signal
import statistics
import threading
import time
import typing
from collections import deque

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg

from coni_tracker.config import ControllerConfig, load_controller_config
from coni_tracker.nodes import interface
from coni_tracker.params import ConfigError, replace

PREFIX = 'controller.'

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


class StartupError(RuntimeError):
    """A node cannot start (bad parameter or config); the message names the parameter."""


# -- typed config <-> ROS parameters -----------------------------------------------------------
def config_fields(cls=ControllerConfig, prefix: str = ''):
    """(dotted name, metadata, type hint) of every leaf field of a config dataclass."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        name = f'{prefix}{f.name}'
        if dataclasses.is_dataclass(hint):
            yield from config_fields(hint, f'{name}.')
        else:
            yield name, f.metadata, hint


def _get(cfg, dotted: str):
    for part in dotted.split('.'):
        cfg = getattr(cfg, part)
    return cfg


def _ros_value(value):
    """Config value -> ROS parameter value (tuples become lists of float/int/str)."""
    if isinstance(value, tuple):
        return list(value)
    return value


def _config_value(value):
    """ROS parameter value -> config value (array.array and lists become lists)."""
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return list(value.tolist() if hasattr(value, 'tolist') else value)
    return value


def descriptor(description: str, *, lo=None, hi=None, kind=float, choices=None,
               read_only: bool = False, unit: str = '') -> ParameterDescriptor:
    """ParameterDescriptor with the description, unit, choices and a range for scalars."""
    text = description
    if unit:
        text += f' [{unit}]'
    constraints = []
    d = ParameterDescriptor(description=text, read_only=read_only)
    if choices:
        constraints.append(f'one of {list(choices)}')
    if lo is not None and hi is not None:
        if kind is float:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi), step=0.0)]
        elif kind is int:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        elif kind == 'array':  # per element, checked by the core
            constraints.append(f'each element in [{lo}, {hi}]')
    d.additional_constraints = '; '.join(constraints)
    return d


class ConfigParameters:
    """The typed controller config of one node, as `config_file` + `controller.*` parameters.

    `sections` are the top-level `ControllerConfig` fields this node uses (e.g. ('preprocess',)).
    `cfg` is the validated config; `on_change(cfg)` is called after a successful
    set_parameters on a `controller.*` parameter.
    """

    def __init__(self, node: Node, sections: tuple[str, ...], on_change=None):
        self.node = node
        self.on_change = on_change
        path = node.declare_parameter(
            'config_file', '', descriptor('controller YAML (nested, config/controller.yaml '
                                          'format); empty: built-in defaults',
                                          read_only=True)).value
        try:
            base = load_controller_config(path or None)
        except ConfigError as exc:
            raise StartupError(f'parameter config_file: {exc}') from None
        self.config_file = path
        self.names: list[str] = []
        for dotted, meta, hint in config_fields():
            if dotted.split('.')[0] not in sections:
                continue
            kind = 'array' if typing.get_origin(hint) is tuple else hint
            d = descriptor(meta.get('doc', ''), lo=meta.get('lo'), hi=meta.get('hi'),
                           kind=kind, choices=meta.get('choices'), unit=meta.get('unit', ''))
            node.declare_parameter(PREFIX + dotted, _ros_value(_get(base, dotted)), d)
            self.names.append(dotted)
        known = {dotted for dotted, _, _ in config_fields()}
        for name in getattr(node, '_parameter_overrides', {}):
            if name.startswith(PREFIX) and name[len(PREFIX):] not in known:
                raise StartupError(f'parameter {name}: no such controller setting')
        self.base = base
        try:
            self.cfg = self._build({})
        except ConfigError as exc:
            raise StartupError(f'parameter {PREFIX}{exc}') from None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def _build(self, changes: dict) -> ControllerConfig:
        values = {d: _config_value(self.node.get_parameter(PREFIX + d).value) for d in self.names}
        values.update(changes)
        return replace(self.base, **values)

    def _validate(self, params) -> SetParametersResult:
        changes = {p.name[len(PREFIX):]: _config_value(p.value) for p in params
                   if p.name.startswith(PREFIX)}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self._build(changes)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=f'{PREFIX}{exc}')
        return SetParametersResult(successful=True)

    def _apply(self, params) -> None:
        if not any(p.name.startswith(PREFIX) for p in params):
            return
        self.cfg = self._build({})
        if self.on_change is not None:
            self.on_change(self.cfg)


def declare(node: Node, name: str, default, description: str, *, lo=None, hi=None,
            unit: str = '', choices=None, read_only: bool = False):
    """Declare a node-level parameter with a descriptor; returns its (validated) value."""
    kind = int if isinstance(default, int) and not isinstance(default, bool) else float
    d = descriptor(description, lo=lo, hi=hi, kind=kind, choices=choices,
                   read_only=read_only, unit=unit)
    value = node.declare_parameter(name, default, d).value
    if choices and value not in choices:
        raise StartupError(f'parameter {name}: {value!r} is not one of {list(choices)}')
    return value


def refuse_choices(choices: dict):
    """on-set callback refusing values outside `choices` ({name: allowed values})."""
    def check(params):
        for p in params:
            if p.name in choices and p.value not in choices[p.name]:
                return SetParametersResult(
                    successful=False,
                    reason=f'{p.name}: {p.value!r} is not one of {list(choices[p.name])}')
        return SetParametersResult(successful=True)
    return check


def refuse_changes(names):
    """on-set callback for parameters read once at start-up (the node would ignore a change)."""
    names = set(names)

    def check(params):
        for p in params:
            if p.name in names:
                return SetParametersResult(successful=False,
                                           reason=f'{p.name} is read at start-up only')
        return SetParametersResult(successful=True)
    return check


# -- input monitoring and diagnostics ----------------------------------------------------------
class TimeBaseWatch:
    """Tells a restarted time base (a restarted simulator, a looping bag) from stray messages.

    A single message stamped before the newest accepted one is dropped and counted; `RUN`
    such messages in a row mean the source's clock went back for good, and the node restarts
    its core object on that time base.
    """

    RUN = 50

    def __init__(self):
        self.run = 0
        self.restarts = 0

    def observe(self, backwards: bool) -> bool:
        """Feed one message; True when the node should restart."""
        self.run = self.run + 1 if backwards else 0
        if self.run < self.RUN:
            return False
        self.run = 0
        self.restarts += 1
        return True


class InputMonitor:
    """Arrival statistics of one input stream: accepted/dropped counts, rate, age, period.

    `stamp` is the message time (node clock base); rates are per second of message time and
    of wall time over the last diagnostics window; ages are of the source sample (stamp minus
    `lead`). `period` is the median of the last intervals
    between accepted stamps and `delay` the median of the last arrival delays (node clock at
    arrival minus stamp): together they decide whether a tick's input is still to come.
    """

    def __init__(self, name: str, timeout: float, lead: float = 0.0):
        self.name = name
        self.timeout = timeout
        self.lead = lead
        self.accepted = 0
        self.dropped = 0
        self.last: float | None = None
        self._intervals: deque[float] = deque(maxlen=9)
        self._delays: deque[float] = deque(maxlen=9)
        self._win_stamps: list[float] = []
        self._win_wall0 = time.monotonic()
        self._win_dropped = 0

    def reset(self) -> None:
        """Forget the stream's timing (after a time-base restart); counters are kept."""
        self.last = None
        self._intervals.clear()
        self._delays.clear()

    def accept(self, stamp: float, now: float | None = None) -> None:
        """A sample stamped `stamp`, arrived at node time `now` (None: not known)."""
        if self.last is not None and stamp > self.last:
            self._intervals.append(stamp - self.last)
        if now is not None:
            self._delays.append(now - stamp)
        self.last = stamp if self.last is None else max(self.last, stamp)
        self.accepted += 1
        self._win_stamps.append(stamp)

    def drop(self, n: int = 1) -> None:
        self.dropped += n
        self._win_dropped += n

    @property
    def period(self) -> float | None:
        return statistics.median(self._intervals) if self._intervals else None

    def live(self, now: float) -> bool:
        return self.last is not None and now - (self.last - self.lead) <= self.timeout

    def caught_up(self, t: float, now: float | None = None, wait: float = 0.0) -> bool:
        """True unless this stream is live and its sample for time t is still to come within
        `wait` seconds of node time `now`.

        The newest sample's source time is s = last - lead (`lead`: how far ahead of its
        source the stamp lies, e.g. a preview); the sample for t has arrived if the next one,
        expected at s + period, is after t (with a quarter-period tolerance for jitter). A
        stream whose samples arrive later than that (their measured arrival delay: a
        relative state as old as the autopilot's telemetry) is not waited for.
        """
        period = self.period
        if self.last is None or period is None:
            return True
        src = self.last - self.lead
        if t - src > self.timeout or src + period > t + 0.25 * period:
            return True
        if now is None or not self._delays:
            return False
        return self.last + period + statistics.median(self._delays) > now + wait

    def window(self, now: float) -> dict:
        """Statistics since the last call (the diagnostics window); resets the window."""
        wall = max(time.monotonic() - self._win_wall0, 1e-9)
        stamps = self._win_stamps
        span = (max(stamps) - min(stamps)) if len(stamps) > 1 else 0.0
        out = {
            f'{self.name} rate [Hz]': (len(stamps) - 1) / span if span > 0 else 0.0,
            f'{self.name} wall rate [Hz]': len(stamps) / wall,
            f'{self.name} age [s]': (now - self.last + self.lead) if self.last is not None
            else float('inf'),
            f'{self.name} accepted': self.accepted,
            f'{self.name} dropped': self.dropped,
            f'{self.name} dropped (window)': self._win_dropped,
        }
        self._win_stamps = []
        self._win_dropped = 0
        self._win_wall0 = time.monotonic()
        return out


def key_values(values: dict) -> list[KeyValue]:
    """{key: value} -> KeyValue list (floats with 6 significant digits)."""
    out = []
    for k, v in values.items():
        if isinstance(v, float):
            v = f'{v:.6g}'
        out.append(KeyValue(key=str(k), value=str(v)))
    return out


def diagnostic_status(node: Node, level, message: str, values: dict,
                      name: str | None = None) -> DiagnosticStatus:
    return DiagnosticStatus(level=level, name=name or f'coni_tracker: {node.get_name()}',
                            message=message, hardware_id=node.get_fully_qualified_name(),
                            values=key_values(values))


class LocalLinks:
    """In-process hand-over between the nodes of one process (`composed_node`), what rclcpp's
    intra-process communication does and rclpy lacks, one step further: the data itself (a
    `PlatformMeasurement`, a `PlatformEstimate`) goes from the producing node's callback to the
    consuming one's, with no message built, serialised or converted back.

    Each channel is what a set of topics carries (CHANNELS). A node built with these links
    that takes a channel (`DiagnosedNode.link_in`) does not subscribe its topics; the producer
    publishes them on DDS only while a subscriber in another process (an observer, a recorder)
    matches (`_ObservedPublisher`). Messages published on those topics by other processes are
    not received in this process.
    """

    CHANNELS: typing.ClassVar[dict[str, tuple[str, ...]]] = {
        'measurement': (interface.MEASURED_IMU, interface.MEASURED_ACCEL),
        'preview': (interface.PREVIEW_TWIST, interface.PREVIEW_ACCEL, interface.CONFIDENCE),
    }

    def __init__(self):
        self.topics = frozenset(t for topics in self.CHANNELS.values() for t in topics)
        self.consumers: dict[str, list] = {name: [] for name in self.CHANNELS}
        self.delivered = dict.fromkeys(self.CHANNELS, 0)

    def send(self, channel: str, data) -> None:
        """Hand `data` to every consumer of `channel`, in the order they linked in."""
        for callback in self.consumers[channel]:
            callback(data)
        self.delivered[channel] += 1


def subscribed(*publishers) -> bool:
    """True if any of `publishers` has a subscriber (for work done only to publish)."""
    return any(p.get_subscription_count() for p in publishers)


class _ObservedPublisher:
    """A publisher on a `LocalLinks` topic: publishes on DDS only while it is observed."""

    RECOUNT_S = 0.25
    """How often the DDS subscriber count is read again [s] (a matched subscriber is served
    at most this late; reading it costs about as much as building the message)."""

    def __init__(self, publisher):
        self._dds = publisher
        self._count, self._counted_at = 0, -math.inf

    def get_subscription_count(self) -> int:
        """The DDS subscriber count, read at most every RECOUNT_S."""
        now = time.monotonic()
        if now - self._counted_at >= self.RECOUNT_S:
            self._count, self._counted_at = self._dds.get_subscription_count(), now
        return self._count

    def publish(self, msg) -> None:
        if self.get_subscription_count():
            self._dds.publish(msg)

    def __getattr__(self, name):
        return getattr(self._dds, name)


@functools.cache
def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def ros_type_name(msg_type) -> str:
    """'pkg/msg/Name' of an rclpy message class (e.g. nav_msgs/msg/Odometry)."""
    return f'{msg_type.__module__.split(".", 1)[0]}/msg/{msg_type.__name__}'


class DiagnosedNode(Node):
    """A Node that publishes `self.diagnostics()` on /diagnostics at 1 Hz of wall time.

    `links` (a `LocalLinks`, composed processes only) carries its channels in-process."""

    DIAGNOSTICS_PERIOD = 1.0

    def __init__(self, name: str, links: LocalLinks | None = None, **kwargs):
        self._links = links
        super().__init__(name, **kwargs)
        self._diag_pub = self.create_publisher(DiagnosticArray, interface.DIAGNOSTICS, 10)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = self.create_timer(self.DIAGNOSTICS_PERIOD, self._publish_diagnostics,
                                             clock=self._steady)
        self._warned: dict[str, bool] = {}
        self.undecodable = 0                 # fast subscriptions' messages that did not decode
        self.invalid_clock = 0               # /clock messages with an invalid time, dropped

    def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
        pub = super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        links = self._links
        return pub if links is None or topic not in links.topics else _ObservedPublisher(pub)

    def link_in(self, channel: str, callback) -> bool:
        """Take `channel` (`LocalLinks.CHANNELS`) in-process: True if this node has links
        (then `callback(data)` receives it and its topics need no subscription)."""
        if self._links is None:
            return False
        self._links.consumers[channel].append(callback)
        return True

    def link_out(self, channel: str, data) -> None:
        """Hand `data` to the in-process consumers of `channel` (none without links)."""
        if self._links is not None:
            self._links.send(channel, data)

    def create_subscription(self, msg_type, topic, callback, qos_profile, *, fast=False,
                            **kwargs):
        """rclpy's; `fast`: decode the serialised message with rosbags (`_fast_decoding`)
        instead of rclpy. Every /clock subscription (rclpy's own TimeSource under
        use_sim_time included) is decoded that way and passes only valid times
        (`_valid_clock`): rclpy raises on a negative time or undecodable bytes inside the
        executor, which ends the node."""
        if topic == interface.CLOCK:
            callback, fast = self._valid_clock(callback), True
        if fast:
            callback, kwargs['raw'] = self._fast_decoding(msg_type, topic, callback), True
        return super().create_subscription(msg_type, topic, callback, qos_profile, **kwargs)

    def _valid_clock(self, callback):
        """`callback` for /clock messages whose time is 0 <= sec, 0 <= nanosec < 1e9, as a
        rosgraph_msgs/Clock (what rclpy's TimeSource takes); others are dropped and counted
        (`invalid_clock`)."""
        def on_clock(msg) -> None:
            c = msg.clock
            if c.sec < 0 or not 0 <= c.nanosec < 1_000_000_000:
                self.invalid_clock += 1
                self.get_logger().warning(f'/clock: invalid time {c.sec} s {c.nanosec} ns '
                                          'dropped', throttle_duration_sec=5.0)
                return
            callback(ClockMsg(clock=TimeMsg(sec=c.sec, nanosec=c.nanosec)))
        return on_clock

    def _fast_decoding(self, msg_type, topic: str, callback):
        """A raw-message callback that decodes the CDR with rosbags' decoder and calls
        `callback` with the result, an object with the message's fields (what the conversions
        read); rclpy builds its message objects 3-4x slower (Odometry 132 vs 29 us, Imu 66 vs
        22 us on a 2-core x86 computer), and on the sensor path that is latency. The decoder
        is generated here, not at the first message (that takes up to 0.1 s, a stall in
        flight). A message that does not decode is dropped and counted (`undecodable`)."""
        store, name = _typestore(), ros_type_name(msg_type)
        store.get_msgdef(name)               # generates and caches the decoder
        deserialize = store.deserialize_cdr

        def on_raw(cdr: bytes) -> None:
            try:
                msg = deserialize(cdr, name)
            except Exception as exc:        # DDS matched the type: corrupt data only
                self.undecodable += 1
                self.get_logger().warning(f'{topic}: undecodable {name} dropped ({exc})',
                                          throttle_duration_sec=5.0)
                return
            callback(msg)
        return on_raw

    def now(self) -> float:
        """Node clock (sim time under use_sim_time) in seconds."""
        return self.get_clock().now().nanoseconds * 1e-9

    def diagnostics(self) -> tuple[int, str, dict]:
        """(level, message, values) of this node's status; overridden by each node."""
        return OK, 'ok', {}

    def _publish_diagnostics(self) -> None:
        level, message, values = self.diagnostics()
        if self.undecodable:
            values['undecodable messages'] = self.undecodable
        if self.invalid_clock:
            values['invalid /clock messages'] = self.invalid_clock
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [diagnostic_status(self, level, message, values)]
        self._diag_pub.publish(msg)

    def warn_once(self, key: str, active: bool, text: str, recovered: str | None = None) -> None:
        """WARN when condition `key` becomes active, INFO when it clears (edge-triggered)."""
        was = self._warned.get(key, False)
        if active and not was:
            self.get_logger().warning(text)
        elif was and not active and recovered:
            self.get_logger().info(recovered)
        self._warned[key] = active


# -- entry points ------------------------------------------------------------------------------
EXECUTORS = ('events', 'single')
EXECUTOR_ENV = 'CONI_TRACKER_EXECUTOR'
DEFAULT_EXECUTOR = 'events'


def make_executor(kind: str | None = None, context=None):
    """The executor `kind` (default: $CONI_TRACKER_EXECUTOR, else DEFAULT_EXECUTOR).

    events: rclpy's EventsExecutor (rclpy.experimental; callbacks dispatched from middleware
    events, far less Python per message); single: rclpy's SingleThreadedExecutor.
    """
    kind = kind or os.environ.get(EXECUTOR_ENV) or DEFAULT_EXECUTOR
    if kind not in EXECUTORS:
        raise StartupError(f'{EXECUTOR_ENV}={kind!r}: expected one of {list(EXECUTORS)}')
    if kind == 'events':
        from rclpy.experimental.events_executor import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def run(node_factory, args=None, name: str | None = None, executor: str | None = None) -> int:
    """The console-script body: init, build the node(s), spin, clean shutdown on SIGINT/SIGTERM.

    `node_factory()` returns one node or a list of them (one executor for all, of kind
    `executor`, see `make_executor`). When the last node has a `finished` future (the
    simulator) the executor spins until it completes. SIGINT/SIGTERM end the spin (within
    SPIN_SLICE); the executor and the nodes are torn down before the context is shut down,
    so no callback runs on a dead context. Start-up errors (bad parameter, bad config) are
    logged as FATAL without a traceback under `name` (default: the factory's NODE_NAME);
    exit code 2.
    """
    from coni_tracker.runtime import die_with_parent, limit_blas_threads, settle_before_loop
    die_with_parent()
    logger = name or getattr(node_factory, 'NODE_NAME', 'coni_tracker')
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stopping = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stopping.set())
    cleaned_up = _start_exit_watchdog(rclpy.get_default_context(), logger, stopping)
    limit_blas_threads()
    try:
        executor = make_executor(executor)
    except StartupError as exc:
        rclpy.logging.get_logger(logger).fatal(str(exc))
        rclpy.try_shutdown()
        return 2
    nodes = []
    code = 0
    try:
        built = node_factory()
        nodes = list(built) if isinstance(built, (list, tuple)) else [built]
        for node in nodes:
            executor.add_node(node)
        settle_before_loop()
        spin(executor, getattr(nodes[-1], 'finished', None), stopping)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (StartupError, ParameterException) as exc:
        rclpy.logging.get_logger(logger).fatal(str(exc))
        code = 2
    except Exception:
        if rclpy.ok() and not stopping.is_set():
            raise
        # a signal during start-up, or the context shut down by another party: a clean stop
    finally:
        stopping.set()
        ignore_signals()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        cleaned_up.set()
    return code


SHUTDOWN_GRACE = 3.0
"""Wall seconds a process may take to finish after it was asked to stop (signal, end of the
run, context shut down) before it exits anyway: a teardown stuck in rclpy or DDS must not
keep the process."""


def _start_exit_watchdog(context, logger: str, stopping: threading.Event) -> threading.Event:
    """A thread that exits the process with 0 if it still runs SHUTDOWN_GRACE after
    `stopping` was set or `context` shut down and the returned event is not set (set it when
    the clean-up is done). The node's work is over by then, and the clean-up ignores further
    signals. Says so on stderr, without the logging machinery, which the stuck code may
    hold."""
    cleaned_up = threading.Event()

    def watch() -> None:
        while context.ok() and not stopping.is_set():
            if cleaned_up.wait(0.25):
                return
        if not cleaned_up.wait(SHUTDOWN_GRACE):
            os.write(2, f'[WARN] [{logger}]: still running {SHUTDOWN_GRACE:g} s after '
                        f'the stop (stuck in rclpy or DDS): exiting\n'.encode())
            os._exit(0)
    threading.Thread(target=watch, name='exit-watchdog', daemon=True).start()
    return cleaned_up


SPIN_SLICE = 0.25
"""Wall seconds per spin call of `spin` (how soon a shutdown is noticed at the latest)."""


def spin(executor, future=None, stopping: threading.Event | None = None) -> None:
    """Spin until `future` completes (None: until shutdown) or `stopping` is set, in slices
    of SPIN_SLICE.

    The slices matter for the EventsExecutor of rclpy 7.1: its `spin()` and an unbounded
    `spin_until_future_complete` neither return on SIGINT/SIGTERM nor sleep while idle.
    """
    future = future if future is not None else Future()
    while not future.done() and not (stopping is not None and stopping.is_set()):
        executor.spin_until_future_complete(future, timeout_sec=SPIN_SLICE)
        if not executor.context.ok():
            raise ExternalShutdownException()


def spin_for(executor, seconds: float) -> None:
    """Run callbacks for `seconds` of wall time (works for both executors of `make_executor`;
    the EventsExecutor of rclpy 7.1 has no working `spin_once`)."""
    executor.spin_until_future_complete(Future(), timeout_sec=seconds)


def ignore_signals() -> None:
    """While shutting down, a second Ctrl-C or SIGTERM must not interrupt the clean-up."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
