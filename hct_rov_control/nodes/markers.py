"""RViz markers: cables as lines coloured by tension, thrusters as arrows scaled by force."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from hct_rov_control.model import HctRovModel

#: Arrow length per newton of thrust [m/N].
ARROW_SCALE = 0.01


def _point(v) -> Point:
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _heat(fraction: float) -> ColorRGBA:
    """Green at 0, yellow at half, red at the limit; grey for NaN."""
    if not np.isfinite(fraction):
        return ColorRGBA(r=0.5, g=0.5, b=0.5, a=1.0)
    f = float(np.clip(fraction, 0.0, 1.0))
    return ColorRGBA(r=min(1.0, 2 * f), g=min(1.0, 2 * (1 - f)), b=0.0, a=1.0)


def actuator_markers(model: HctRovModel, oMb: pin.SE3, tensions, thrusts, stamp: Time,
                     namespace: str) -> MarkerArray:
    """One LINE_LIST for the cables (per-vertex colours) and one ARROW per thruster."""
    out = MarkerArray()
    cables = Marker(ns=f'{namespace}/cables', id=0, type=Marker.LINE_LIST, action=Marker.ADD)
    cables.header.frame_id = model.frame_id
    cables.header.stamp = stamp
    cables.scale.x = 0.02
    cables.pose.orientation.w = 1.0
    attach = model.cables.attachments @ oMb.rotation.T + oMb.translation
    for i in range(model.m):
        colour = _heat(tensions[i] / model.cables.tension_max[i])
        cables.points += [_point(model.cables.anchors[i]), _point(attach[i])]
        cables.colors += [colour, colour]
    out.markers.append(cables)
    origins = model.thrusters.positions @ oMb.rotation.T + oMb.translation
    directions = model.thrusters.directions @ oMb.rotation.T
    for j in range(model.p):
        arrow = Marker(ns=f'{namespace}/thrusters', id=j, type=Marker.ARROW, action=Marker.ADD)
        arrow.header.frame_id = model.frame_id
        arrow.header.stamp = stamp
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.015, 0.03, 0.03
        arrow.pose.orientation.w = 1.0
        tip = origins[j] + directions[j] * ARROW_SCALE * float(thrusts[j])
        arrow.points = [_point(origins[j]), _point(tip)]
        limit = model.thrusters.force_max[j] if thrusts[j] >= 0 else -model.thrusters.force_min[j]
        arrow.color = _heat(abs(thrusts[j]) / max(limit, 1e-9))
        out.markers.append(arrow)
    return out
