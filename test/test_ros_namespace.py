"""One UAV's stack in a namespace: its own topics under it, the shared ones global."""
import time

import pytest

pytest.importorskip('rclpy')

import ros_support

from coni_tracker.tools.launcher import (
    ProcessGroup,
    default_params_file,
    settings_file,
    start_onboard,
)

ros_support.isolate()
EXPECTED_PUB = {'/uav7/uav/cmd/rate_thrust', '/uav7/uav/mpc/telemetry', '/uav7/uav/mpc/config',
                '/diagnostics'}
EXPECTED_SUB = {'/uav7/uav/relative/odom', '/uav7/uav/reference'}


def test_the_onboard_stack_in_a_namespace_keeps_the_shared_topics_global(tmp_path):
    group = ProcessGroup(log_dir=tmp_path)
    onboard, = start_onboard(group, ['--params-file', str(default_params_file()),
                                     '--params-file', str(settings_file('sim', 'lockstep'))],
                             namespace='uav7')
    assert onboard == 'uav7/onboard'
    stack = group.procs[onboard].popen
    try:
        with ros_support.ros_context() as ctx:
            import rclpy
            node = rclpy.create_node('probe', context=ctx)

            def graph(kind, name):
                get = getattr(node, f'get_{kind}_names_and_types_by_node')
                try:
                    return {topic for topic, _ in get(name, '/uav7')}
                except Exception:           # the node is not discovered yet
                    return set()

            def seen():
                return (graph('publisher', 'mpc'), graph('subscriber', 'mpc'),
                        graph('subscriber', 'imu_preprocessor'))
            deadline = time.monotonic() + 90.0
            # discovery brings each node's publishers and subscriptions in its own time
            while not (EXPECTED_PUB <= (g := seen())[0] and EXPECTED_SUB <= g[1]
                       and '/ugv/imu' in g[2]):
                assert stack.poll() is None, group.tail(onboard)
                if time.monotonic() > deadline:
                    break
                time.sleep(0.5)
            mpc_pub, mpc_sub, pre_sub = seen()
            lockstep = _parameter(node, ctx, '/uav7/mpc', 'lockstep')
            node.destroy_node()
    finally:
        group.stop()
    assert (tmp_path / 'uav7' / 'onboard.log').is_file()         # the process's own log
    assert EXPECTED_PUB <= mpc_pub, mpc_pub
    assert EXPECTED_SUB <= mpc_sub, mpc_sub
    assert '/uav7/diagnostics' not in mpc_pub
    assert '/ugv/imu' in pre_sub                      # the UGV's own IMU: one for every UAV
    assert not any(t.startswith('/uav/') for t in mpc_pub | mpc_sub | pre_sub)
    assert lockstep is True      # the launch settings' /**/mpc section reached /uav7/mpc


def _parameter(node, ctx, fqn: str, name: str, field: str = 'bool_value'):
    """The value (ParameterValue `field`) of parameter `name` of node `fqn`, through its
    get_parameters service."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor
    client = node.create_client(GetParameters, f'{fqn}/get_parameters')
    assert client.wait_for_service(timeout_sec=30.0), f'{fqn}/get_parameters'
    future = client.call_async(GetParameters.Request(names=[name]))
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.spin_until_future_complete(future, timeout_sec=30.0)
    executor.remove_node(node)
    return getattr(future.result().values[0], field)
