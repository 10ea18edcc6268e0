"""RViz markers: cables as lines coloured by tension, thrusters as arrows scaled by force, the
actuators out of service and the slack cables marked, a status text over the vehicle, and the
pool (its frame, floor, water surface and anchors).

Namespaces (docs/visualization.md): `<node>/cables`, `<node>/thrusters`, `<node>/status`
from each node that draws the actuators (allocator_node: its commands at the estimated pose;
mock_hardware_node: the simulated truth), `pool/frame`, `pool/floor`, `pool/surface`,
`pool/anchors` from allocator_node, and `trajectory/goal`, `trajectory/phase` from
trajectory_node."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from hct_rov_control.model import HctRovModel

#: Arrow length per newton of thrust [m/N].
ARROW_SCALE = 0.01
#: Below this tension [N] a cable is drawn slack (a load cell's slack reading).
SLACK_TENSION = 0.5
#: An actuator out of service (failed, or masked) [magenta], a slack cable [light blue].
OUT_OF_SERVICE = ColorRGBA(r=1.0, g=0.0, b=1.0, a=1.0)
SLACK = ColorRGBA(r=0.55, g=0.75, b=1.0, a=1.0)


def _point(v) -> Point:
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _heat(fraction: float) -> ColorRGBA:
    """Green at 0, yellow at half, red at the limit; grey for NaN."""
    if not np.isfinite(fraction):
        return ColorRGBA(r=0.5, g=0.5, b=0.5, a=1.0)
    f = float(np.clip(fraction, 0.0, 1.0))
    return ColorRGBA(r=min(1.0, 2 * f), g=min(1.0, 2 * (1 - f)), b=0.0, a=1.0)


def _marker(model: HctRovModel, ns: str, id_: int, kind: int, stamp: Time) -> Marker:
    marker = Marker(ns=ns, id=id_, type=kind, action=Marker.ADD)
    marker.header.frame_id = model.frame_id
    marker.header.stamp = stamp
    marker.pose.orientation.w = 1.0
    return marker


def _text(model: HctRovModel, ns: str, at, above: float, height: float, colour: ColorRGBA,
          words: str, stamp: Time) -> Marker:
    """Text facing the viewer, `above` [m] over the point `at`, `height` [m] tall."""
    text = _marker(model, ns, 0, Marker.TEXT_VIEW_FACING, stamp)
    text.pose.position = _point(np.asarray(at) + np.array([0.0, 0.0, above]))
    text.scale.z = height
    text.color = colour
    text.text = words
    return text


def actuator_markers(model: HctRovModel, oMb: pin.SE3, tensions, thrusts, stamp: Time,
                     namespace: str, out_of_service: Sequence[str] = (),
                     status: str | None = None) -> MarkerArray:
    """One LINE_LIST for the cables (per-vertex colours: by tension, slack, out of service),
    one ARROW per thruster (by force, or out of service), and the `status` text over the
    vehicle when given."""
    out = MarkerArray()
    cables = _marker(model, f'{namespace}/cables', 0, Marker.LINE_LIST, stamp)
    cables.scale.x = 0.02
    attach = model.cables.attachments @ oMb.rotation.T + oMb.translation
    for i, name in enumerate(model.cables.names):
        colour = OUT_OF_SERVICE if name in out_of_service else \
            SLACK if tensions[i] < SLACK_TENSION else \
            _heat(tensions[i] / model.cables.tension_max[i])
        cables.points += [_point(model.cables.anchors[i]), _point(attach[i])]
        cables.colors += [colour, colour]
    out.markers.append(cables)
    origins = model.thrusters.positions @ oMb.rotation.T + oMb.translation
    directions = model.thrusters.directions @ oMb.rotation.T
    for j, name in enumerate(model.thrusters.names):
        arrow = _marker(model, f'{namespace}/thrusters', j, Marker.ARROW, stamp)
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.015, 0.03, 0.03
        # (An actuator out of service still shows where it is: a stub of 5 cm.)
        length = 0.05 if name in out_of_service else ARROW_SCALE * float(thrusts[j])
        arrow.points = [_point(origins[j]), _point(origins[j] + directions[j] * length)]
        limit = model.thrusters.force_max[j] if thrusts[j] >= 0 else -model.thrusters.force_min[j]
        arrow.color = OUT_OF_SERVICE if name in out_of_service else \
            _heat(abs(thrusts[j]) / max(limit, 1e-9))
        out.markers.append(arrow)
    if status is not None:
        out.markers.append(_text(model, f'{namespace}/status', oMb.translation, 0.6, 0.12,
                                 ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0), status, stamp))
    return out


def pool_markers(model: HctRovModel, stamp: Time) -> MarkerArray:
    """The pool as the model has it: the frame the anchors span (its edges), the floor
    (z = 0) and the water surface under it, and the anchors."""
    out = MarkerArray()
    anchors = model.cables.anchors
    low, high = anchors.min(axis=0), anchors.max(axis=0)
    frame = _marker(model, 'pool/frame', 0, Marker.LINE_LIST, stamp)
    frame.scale.x = 0.01
    frame.color = ColorRGBA(r=0.8, g=0.8, b=0.8, a=1.0)
    corners = [(x, y) for x, y in ((low[0], low[1]), (high[0], low[1]), (high[0], high[1]),
                                   (low[0], high[1]))]
    for k, (x, y) in enumerate(corners):
        nx, ny = corners[(k + 1) % 4]
        for z in (0.0, float(high[2])):
            frame.points += [_point((x, y, z)), _point((nx, ny, z))]
        frame.points += [_point((x, y, 0.0)), _point((x, y, float(high[2])))]
    out.markers.append(frame)
    centre = 0.5 * (low + high)
    for ns, z, colour in (('pool/floor', 0.0, ColorRGBA(r=0.35, g=0.35, b=0.35, a=0.6)),
                          ('pool/surface', model.water.surface_height,
                           ColorRGBA(r=0.2, g=0.5, b=1.0, a=0.25))):
        sheet = _marker(model, ns, 0, Marker.CUBE, stamp)
        sheet.pose.position = _point((centre[0], centre[1], z))
        sheet.scale.x, sheet.scale.y, sheet.scale.z = float(high[0] - low[0]), \
            float(high[1] - low[1]), 0.005
        sheet.color = colour
        out.markers.append(sheet)
    points = _marker(model, 'pool/anchors', 0, Marker.SPHERE_LIST, stamp)
    points.scale.x = points.scale.y = points.scale.z = 0.06
    points.color = ColorRGBA(r=1.0, g=0.85, b=0.0, a=1.0)
    points.points = [_point(a) for a in anchors]
    out.markers.append(points)
    return out


def plan_markers(model: HctRovModel, oMgoal: pin.SE3, phase: str, stamp: Time) -> MarkerArray:
    """The plan's goal (an arrow along its x axis, 0.3 m) and the mission's phase, as text
    over it (`trajectory/goal`, `trajectory/phase`)."""
    out = MarkerArray()
    goal = _marker(model, 'trajectory/goal', 0, Marker.ARROW, stamp)
    goal.scale.x, goal.scale.y, goal.scale.z = 0.03, 0.06, 0.06
    goal.color = ColorRGBA(r=0.1, g=1.0, b=0.1, a=1.0)
    tip = oMgoal.translation + 0.3 * oMgoal.rotation[:, 0]
    goal.points = [_point(oMgoal.translation), _point(tip)]
    out.markers.append(goal)
    out.markers.append(_text(model, 'trajectory/phase', oMgoal.translation, 0.35, 0.1,
                             ColorRGBA(r=0.6, g=1.0, b=0.6, a=1.0), phase, stamp))
    return out
