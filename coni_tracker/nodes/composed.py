"""composed_node: the nodes in one process and one executor (rclpy has no component container).

    composed_node [--no-sim] --ros-args --params-file config/ros_params.yaml

Each node reads its own section of the params file, exactly as when it runs alone. With the
simulator (default) the process ends when the scenario does.
"""
from __future__ import annotations

import argparse
import sys

from rclpy.utilities import remove_ros_args

from coni_tracker.nodes.base import run
from coni_tracker.nodes.imu_preprocessor_node import ImuPreprocessorNode
from coni_tracker.nodes.mpc_node import MpcNode
from coni_tracker.nodes.ukf_node import UkfNode

ONBOARD = (ImuPreprocessorNode, UkfNode, MpcNode)


def build(with_sim: bool = True, context=None, overrides: dict | None = None) -> list:
    """The nodes (simulator last), each built with its `parameter_overrides` from
    `overrides[node_name]` (a list of rclpy Parameters)."""
    from sim_bridge.sim_node import SimNode
    classes = (*ONBOARD, SimNode) if with_sim else ONBOARD
    overrides = overrides or {}
    return [cls(context=context, parameter_overrides=overrides.get(cls.NODE_NAME, []))
            for cls in classes]


def main(args=None) -> int:
    argv = remove_ros_args(sys.argv if args is None else args)
    p = argparse.ArgumentParser(prog='composed_node', description=__doc__.splitlines()[0])
    p.add_argument('--no-sim', action='store_true', help='only the three onboard nodes')
    opts = p.parse_args(argv[1:])
    return run(lambda: build(not opts.no_sim), args, name='composed_node')


if __name__ == '__main__':
    sys.exit(main())
