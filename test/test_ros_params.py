"""ROS parameters of the nodes: one source of truth (the typed config), ranges, refusals."""
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip('rclpy')

import ros_support
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter

from coni_tracker.config import ControllerConfig
from coni_tracker.nodes.imu_preprocessor_node import ImuPreprocessorNode
from coni_tracker.nodes.mpc_node import MpcNode
from coni_tracker.nodes.params import StartupError, config_fields
from coni_tracker.nodes.ukf_node import UkfNode
from sim_bridge.sim_node import SimNode

ROOT = Path(__file__).resolve().parents[1]
ros_support.isolate()


def make(cls, ctx, **overrides):
    return cls(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                 for k, v in overrides.items()])


def test_every_controller_field_is_a_described_parameter_with_its_range(ctx):
    node = make(MpcNode, ctx)
    try:
        names = {p for p in node._parameters}
        for dotted, _meta, _ in config_fields(ControllerConfig):
            section = dotted.split('.')[0]
            if section == 'preprocess':
                continue                      # the MPC node does not use these
            assert f'controller.{dotted}' in names
        d = node.describe_parameter('controller.mpc.horizon')
        assert 'prediction horizon' in d.description and '[steps]' in d.description
        assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (2, 400)
        d = node.describe_parameter('controller.scheduling.kappa_omega')
        assert d.floating_point_range[0].to_value == 1e3
        d = node.describe_parameter('controller.mpc.terminal')
        assert "one of ['dare', 'table']" in d.additional_constraints
        assert node.describe_parameter('config_file').read_only
        assert node.get_parameter('controller.mpc.horizon').value == ControllerConfig().mpc.horizon
    finally:
        node.destroy_node()


def test_out_of_range_value_is_refused_at_start_up_naming_the_parameter(ctx):
    with pytest.raises(ParameterException, match=r'controller\.mpc\.horizon'):
        make(MpcNode, ctx, **{'controller.mpc.horizon': 1000})
    with pytest.raises(StartupError, match=r'controller\.preprocess\.lever_arm\[0\]'):
        make(ImuPreprocessorNode, ctx, **{'controller.preprocess.lever_arm': [20.0, 0.0, 0.0]})
    with pytest.raises(StartupError, match=r'controller\.mpc: control_horizon'):
        make(MpcNode, ctx, **{'controller.mpc.control_horizon': 70})
    with pytest.raises(StartupError, match=r'controller\.variant'):
        make(UkfNode, ctx, **{'controller.variant': 'bogus'})
    with pytest.raises(StartupError, match=r'controller\.mpc\.horizn: no such controller setting'):
        make(MpcNode, ctx, **{'controller.mpc.horizn': 30})
    with pytest.raises(StartupError, match='config_file'):
        make(UkfNode, ctx, config_file='/nonexistent/controller.yaml')
    with pytest.raises(StartupError, match='use_sim_time'):
        make(SimNode, ctx, use_sim_time=True)
    with pytest.raises(StartupError, match='parameter mode'):
        make(SimNode, ctx, mode='fast')


def test_set_parameters_validates_through_the_typed_config(ctx):
    node = make(MpcNode, ctx)
    try:
        res = node.set_parameters([Parameter('controller.mpc.horizon', value=1000)])[0]
        assert not res.successful and 'controller.mpc.horizon' in res.reason
        res = node.set_parameters([Parameter('controller.mpc.control_horizon', value=61)])[0]
        assert not res.successful and 'control_horizon must not exceed horizon' in res.reason
        res = node.set_parameters([Parameter('controller.mpc.horizon', value=2.5)])[0]
        assert not res.successful                       # wrong type
        res = node.set_parameters([Parameter('lockstep', value=True)])[0]
        assert not res.successful                       # read at start-up only
        assert node.cfg.mpc.horizon == 60
        old = node.controller
        res = node.set_parameters([Parameter('controller.mpc.horizon', value=40)])[0]
        assert res.successful
        assert node.cfg.mpc.horizon == 40 and node.controller is not old
        assert node.controller.cfg.mpc.horizon == 40
        res = node.set_parameters([Parameter('reference_yaw', value=0.5)])[0]
        assert res.successful and node.controller.yaw_ref == 0.5
        res = node.set_parameters([Parameter('reference_position', value=[0.0, 1.0])])[0]
        assert not res.successful and 'reference_position' in res.reason
        res = node.set_parameters([Parameter('reference_position', value=[0.5, 0.0, 2.0])])[0]
        assert res.successful and list(node.controller.p_ref) == [0.5, 0.0, 2.0]
    finally:
        node.destroy_node()


def test_config_file_gives_the_defaults_and_overrides_win(ctx, tmp_path):
    cfg = tmp_path / 'controller.yaml'
    cfg.write_text('mpc:\n  horizon: 30\n  control_horizon: 20\nvariant: no_aw\n')
    node = make(MpcNode, ctx, config_file=str(cfg), **{'controller.mpc.control_horizon': 10})
    try:
        assert node.get_parameter('controller.mpc.horizon').value == 30
        assert node.cfg.mpc.horizon == 30 and node.cfg.mpc.control_horizon == 10
        assert node.cfg.variant == 'no_aw'
    finally:
        node.destroy_node()


def test_the_shipped_params_file_loads_into_every_node(ctx):
    params = ROOT / 'config' / 'ros_params.yaml'
    nodes = []
    try:
        for cls in (ImuPreprocessorNode, UkfNode, MpcNode, SimNode):
            nodes.append(cls(context=ctx, cli_args=['--ros-args', '--params-file', str(params)]))
        pre, ukf, mpc, sim = nodes
        assert pre.params.cfg == ControllerConfig()     # the file restates the defaults
        assert ukf.cfg == ControllerConfig() and mpc.cfg == ControllerConfig()
        assert list(mpc.get_parameter('reference_position').value) == [0.0, 0.0, 1.5]
        assert sim.scenario.name == 'high_dynamic' and sim.cfg.mode == 'lockstep'
    finally:
        for n in nodes:
            n.destroy_node()


def test_bad_value_on_the_command_line_exits_2_without_traceback():
    proc = subprocess.run(
        [sys.executable, '-m', 'coni_tracker.nodes.mpc_node', '--ros-args',
         '-p', 'controller.mpc.horizon:=1000'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'controller.mpc.horizon' in proc.stderr
    assert 'Traceback' not in proc.stderr


def test_the_qos_of_the_endpoints_a_deployment_meets_can_be_overridden(ctx):
    """REP-2003 by default (sensor subscriptions best effort, setpoints reliable), and
    rclpy's qos_overrides parameters where another program's QoS must be met."""
    from rclpy.qos import ReliabilityPolicy

    from coni_tracker.nodes import interface

    def build(cls, ns, **overrides):       # its own namespace: other tests' nodes stay apart
        return cls(context=ctx, namespace=ns, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides.items()])

    def qos(node, topic, kind):
        info = getattr(node, f'get_{kind}s_info_by_topic')(topic)
        return [i.qos_profile.reliability for i in info
                if i.node_namespace == node.get_namespace()]

    pre = build(ImuPreprocessorNode, '/qos_a')
    assert qos(pre, '/ugv/imu', 'subscription') == [ReliabilityPolicy.BEST_EFFORT]
    pre.destroy_node()
    pre = build(ImuPreprocessorNode, '/qos_b',
                **{'qos_overrides./ugv/imu.subscription.reliability': 'reliable'})
    assert qos(pre, '/ugv/imu', 'subscription') == [ReliabilityPolicy.RELIABLE]
    pre.destroy_node()
    assert interface.SENSOR_SUB_QOS.reliability == ReliabilityPolicy.BEST_EFFORT   # unshared
    mpc = build(MpcNode, '/qos_c', **{
        'qos_overrides./qos_c/uav/cmd/rate_thrust.publisher.reliability': 'best_effort'})
    assert qos(mpc, '/qos_c/uav/cmd/rate_thrust', 'publisher') == [
        ReliabilityPolicy.BEST_EFFORT]
    assert qos(mpc, '/qos_c/uav/relative/odom', 'subscription') == [
        ReliabilityPolicy.BEST_EFFORT]
    mpc.destroy_node()
