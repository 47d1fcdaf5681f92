"""composed_node: the nodes in one process and one executor (rclpy has no component container).

    composed_node [--no-sim] [--rt-priority N] --ros-args --params-file config/ros_params.yaml

Each node reads its own section of the params file, exactly as when it runs alone. With the
simulator (default) the process ends when the scenario does. The three onboard nodes hand
their measurements and previews to each other in-process (`LocalLinks`: the objects
themselves, no message, no serialisation, no middleware hop; the topics are still published
on DDS while another process subscribes).
"""
from __future__ import annotations

import sys

from coni_tracker.nodes.imu_preprocessor_node import ImuPreprocessorNode
from coni_tracker.nodes.links import LocalLinks
from coni_tracker.nodes.mpc_node import MpcNode
from coni_tracker.nodes.process import process_args, run
from coni_tracker.nodes.ukf_node import UkfNode

ONBOARD = (ImuPreprocessorNode, UkfNode, MpcNode)


def build(with_sim: bool = True, context=None, overrides: dict | None = None,
          intra_process: bool = False) -> list:
    """The nodes (simulator last), each built with its `parameter_overrides` from
    `overrides[node_name]` (a list of rclpy Parameters); with `intra_process` the onboard
    nodes hand their measurements and previews over `LocalLinks` instead of DDS."""
    from sim_bridge.sim_node import SimNode
    classes = (*ONBOARD, SimNode) if with_sim else ONBOARD
    overrides = overrides or {}
    links = LocalLinks() if intra_process else None
    return [cls(context=context, parameter_overrides=overrides.get(cls.NODE_NAME, []),
                **({'links': links} if cls in ONBOARD else {}))
            for cls in classes]


def main(args=None) -> int:
    opts = process_args('composed_node', args, add=lambda p: p.add_argument(
        '--no-sim', action='store_true', help='only the three onboard nodes'))
    return run(lambda: build(not opts.no_sim, intra_process=True), args,
               name='composed_node', options=opts)


if __name__ == '__main__':
    sys.exit(main())
