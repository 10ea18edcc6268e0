"""The vehicle as a URDF, generated from the model (no rclpy): what `robot_description` carries
and `hct-rov urdf` writes, so that RViz's RobotModel, Foxglove's 3-D panel and pinocchio see
the vehicle the controller believes in.

One link, `base_link`, holds the whole rigid body: `vehicle.mass` at `vehicle.com` with
`vehicle.inertia` (about the COM, body axes), and a box as the hull, spanning the attachment
points and the thrusters. Fixed child links, massless, mark what the suite names:

- `<cable>_attachment` at each cable's attachment point B_i;
- `<thruster>` at each thruster's position C_j, its x axis along the thrust direction v_j
  (a positive force pushes the vehicle along it), drawn as a short cylinder;
- `gripper` at the payload point.

The anchors are in the world frame, not on the vehicle: they are static transforms of the
pool, not links of this robot. Names follow REP-103 (x forward, z up, metres, radians).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from hct_rov_control.model import HctRovModel

FloatArray = np.ndarray

#: The hull box drawn around the attachments and thrusters grows by this on each side [m].
HULL_MARGIN = 0.05
#: A thruster's marker cylinder: radius and length [m] (a T200 is 100 mm across).
THRUSTER_RADIUS, THRUSTER_LENGTH = 0.05, 0.11


def _vector(v: FloatArray | list[float]) -> str:
    return ' '.join(f'{float(x):.9g}' for x in v)


def frame_along(direction: FloatArray) -> FloatArray:
    """A rotation (3, 3) whose x axis is `direction` (any roll about it: the first of y, z
    that is not parallel to it completes the frame)."""
    x = np.asarray(direction, dtype=float)
    x = x / np.linalg.norm(x)
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def _fixed_child(robot: ET.Element, name: str, xyz: FloatArray,
                 rpy: FloatArray | None = None) -> ET.Element:
    link = ET.SubElement(robot, 'link', name=name)
    joint = ET.SubElement(robot, 'joint', name=f'{name}_joint', type='fixed')
    ET.SubElement(joint, 'parent', link='base_link')
    ET.SubElement(joint, 'child', link=name)
    ET.SubElement(joint, 'origin', xyz=_vector(xyz),
                  rpy='0 0 0' if rpy is None else _vector(rpy))
    return link


def hull_box(model: HctRovModel) -> tuple[FloatArray, FloatArray]:
    """The hull box drawn: its centre and size in base_link [m] (3,), (3,)."""
    points = np.vstack([model.cables.attachments, model.thrusters.positions])
    low, high = points.min(axis=0) - HULL_MARGIN, points.max(axis=0) + HULL_MARGIN
    return (low + high) / 2.0, high - low


def urdf(model: HctRovModel, name: str = 'hct_rov') -> str:
    """The URDF of the model's vehicle (module docstring), as a string."""
    v = model.vehicle
    robot = ET.Element('robot', name=name)
    base = ET.SubElement(robot, 'link', name='base_link')
    inertial = ET.SubElement(base, 'inertial')
    ET.SubElement(inertial, 'origin', xyz=_vector(v.com), rpy='0 0 0')
    ET.SubElement(inertial, 'mass', value=f'{v.mass:.9g}')
    J = v.inertia  # about the COM, body axes: the inertial frame's, as URDF has it
    ET.SubElement(inertial, 'inertia', ixx=f'{J[0, 0]:.9g}', ixy=f'{J[0, 1]:.9g}',
                  ixz=f'{J[0, 2]:.9g}', iyy=f'{J[1, 1]:.9g}', iyz=f'{J[1, 2]:.9g}',
                  izz=f'{J[2, 2]:.9g}')
    centre, size = hull_box(model)
    visual = ET.SubElement(base, 'visual', name='hull')
    ET.SubElement(visual, 'origin', xyz=_vector(centre), rpy='0 0 0')
    ET.SubElement(ET.SubElement(visual, 'geometry'), 'box', size=_vector(size))
    ET.SubElement(ET.SubElement(visual, 'material', name='hull'), 'color',
                  rgba='0.95 0.75 0.1 0.6')
    for cable, point in zip(model.cables.names, model.cables.attachments):
        _fixed_child(robot, f'{cable}_attachment', point)
    for thruster, position, direction in zip(model.thrusters.names, model.thrusters.positions,
                                             model.thrusters.directions):
        rpy = pin.rpy.matrixToRpy(frame_along(direction))
        link = _fixed_child(robot, thruster, position, rpy)
        shape = ET.SubElement(link, 'visual', name=f'{thruster}_body')
        # A URDF cylinder runs along its z axis: turned onto the thrust's x axis.
        ET.SubElement(shape, 'origin', xyz='0 0 0', rpy=_vector([0.0, np.pi / 2, 0.0]))
        ET.SubElement(ET.SubElement(shape, 'geometry'), 'cylinder',
                      radius=f'{THRUSTER_RADIUS:g}', length=f'{THRUSTER_LENGTH:g}')
        ET.SubElement(ET.SubElement(shape, 'material', name='thruster'), 'color',
                      rgba='0.2 0.2 0.2 1')
    _fixed_child(robot, 'gripper', v.gripper)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding='unicode') + '\n'
