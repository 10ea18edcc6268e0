"""The markers (hct_rov_control/nodes/markers.py): what each namespace draws, and how an
actuator out of service and a slack cable look (message objects; no ROS graph)."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker

from hct_rov_control.kinematics import pose_to_se3
from hct_rov_control.nodes.markers import (OUT_OF_SERVICE, SLACK, actuator_markers,
                                           plan_markers, pool_markers)


def _by_ns(array):
    return {(m.ns, m.id): m for m in array.markers}


def test_every_actuator_is_drawn_and_those_out_of_service_and_slack_show_it(lirmm):
    oMb = pose_to_se3(lirmm.home)
    tensions = np.array([300.0, 0.0, 120.0, 80.0])     # cable2 slack
    thrusts = np.array([10.0, -20.0, 0.0, 5.0, 30.0, 0.0, -40.0, 15.0])
    drawn = _by_ns(actuator_markers(lirmm, oMb, tensions, thrusts, Time(), 'allocator',
                                    ('cable3', 't6'), 'hct: ok; out: cable3, t6'))
    cables = drawn[('allocator/cables', 0)]
    assert cables.type == Marker.LINE_LIST and len(cables.points) == 2 * lirmm.m
    colours = cables.colors[::2]
    assert colours[1] == SLACK and colours[2] == OUT_OF_SERVICE
    assert colours[0] not in (SLACK, OUT_OF_SERVICE) and colours[0].r > colours[3].r  # hotter
    arrows = [drawn[('allocator/thrusters', j)] for j in range(lirmm.p)]
    assert arrows[5].color == OUT_OF_SERVICE and arrows[4].color != OUT_OF_SERVICE
    tip = np.array([arrows[4].points[1].x, arrows[4].points[1].y, arrows[4].points[1].z])
    base = np.array([arrows[4].points[0].x, arrows[4].points[0].y, arrows[4].points[0].z])
    assert np.linalg.norm(tip - base) == pytest.approx(0.30, rel=1e-9)  # 30 N at 1 cm/N
    status = drawn[('allocator/status', 0)]
    assert status.type == Marker.TEXT_VIEW_FACING and status.text == 'hct: ok; out: cable3, t6'
    assert status.pose.position.z > oMb.translation[2]
    assert {m.header.frame_id for m in drawn.values()} == {lirmm.frame_id}


def test_the_pool_is_drawn_from_the_model(lirmm):
    drawn = _by_ns(pool_markers(lirmm, Time()))
    assert set(drawn) == {('pool/frame', 0), ('pool/floor', 0), ('pool/surface', 0),
                          ('pool/anchors', 0)}
    anchors = [(p.x, p.y, p.z) for p in drawn[('pool/anchors', 0)].points]
    np.testing.assert_allclose(anchors, lirmm.cables.anchors)
    assert drawn[('pool/surface', 0)].pose.position.z == lirmm.water.surface_height
    assert drawn[('pool/floor', 0)].pose.position.z == 0.0
    top = max(p.z for p in drawn[('pool/frame', 0)].points)
    assert top == float(np.max(lirmm.cables.anchors[:, 2]))


def test_the_goal_and_the_phase_are_drawn_where_the_plan_ends(lirmm):
    oMgoal = pose_to_se3([1.6, 2.211, 0.0, 0.0, 0.0, -0.322645])
    drawn = _by_ns(plan_markers(lirmm, oMgoal, 'segment 1 of 2: moving', Time()))
    arrow = drawn[('trajectory/goal', 0)]
    start = np.array([arrow.points[0].x, arrow.points[0].y, arrow.points[0].z])
    tip = np.array([arrow.points[1].x, arrow.points[1].y, arrow.points[1].z])
    np.testing.assert_allclose(start, oMgoal.translation)
    np.testing.assert_allclose((tip - start) / 0.3, oMgoal.rotation[:, 0], atol=1e-12)
    assert drawn[('trajectory/phase', 0)].text == 'segment 1 of 2: moving'
