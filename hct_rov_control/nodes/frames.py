"""The suite's frames as tf2 broadcasts them: `/tf` and `/tf_static` messages (node side).

- `pool -> base_link`: the estimated pose, from estimator_node at every estimate; the mock
  driver publishes its simulated truth as `pool -> base_link_truth`.
- `/tf_static`, in one latched message as tf2's static broadcaster sends it: `pool ->
  <cable>_anchor` at each anchor A_i, and `base_link ->` each `<cable>_attachment`, each
  thruster (its x axis along the thrust, as the URDF has it: hct_rov_control.urdf) and the
  `gripper`.

Names after REP-103/105: `pool` is the world (z up, on the floor), `base_link` the body. The
topics are absolute, as tf2 has them; two vehicles on one domain need frame prefixes.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import TransformStamped
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from tf2_msgs.msg import TFMessage

from hct_rov_control.kinematics import quaternion_from_rotation
from hct_rov_control.model import HctRovModel
from hct_rov_control.nodes.common import LATCHED_QOS
from hct_rov_control.urdf import frame_along

#: tf2's own profiles: /tf reliable, depth 100; /tf_static latched, depth 1.
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    history=HistoryPolicy.KEEP_LAST)
TF_STATIC_QOS = LATCHED_QOS


def fill_transform(msg: TransformStamped, translation, quaternion_xyzw) -> TransformStamped:
    """Set msg's transform to a translation [m] (3,) and an (x, y, z, w) rotation."""
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = (float(v) for v in translation)
    r.x, r.y, r.z, r.w = (float(v) for v in quaternion_xyzw)
    return msg


def static_transforms(model: HctRovModel, stamp) -> TFMessage:
    """The model's fixed frames (module docstring), stamped `stamp` (builtin_interfaces/Time)."""
    out = []

    def add(parent: str, child: str, translation, R: np.ndarray | None = None) -> None:
        msg = TransformStamped(child_frame_id=child)
        msg.header.stamp, msg.header.frame_id = stamp, parent
        out.append(fill_transform(msg, translation, (0.0, 0.0, 0.0, 1.0) if R is None
                                  else quaternion_from_rotation(R)))
    for cable, anchor, point in zip(model.cables.names, model.cables.anchors,
                                    model.cables.attachments):
        add(model.frame_id, f'{cable}_anchor', anchor)
        add('base_link', f'{cable}_attachment', point)
    for thruster, position, direction in zip(model.thrusters.names, model.thrusters.positions,
                                             model.thrusters.directions):
        add('base_link', thruster, position, frame_along(direction))
    add('base_link', 'gripper', model.vehicle.gripper)
    return TFMessage(transforms=out)
