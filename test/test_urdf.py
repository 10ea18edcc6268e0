"""The URDF generated from the model: pinocchio reads it as the model's rigid body."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hct_rov_control.model import model_from_parameters
from hct_rov_control.urdf import urdf

from conftest import hct_rov


@pytest.fixture(params=['shipped', 'off_centre'])
def model(request, lirmm):
    """The shipped vehicle, and one whose COM and inertia are off every axis (the URDF must
    carry them, not the shipped numbers)."""
    if request.param == 'shipped':
        return lirmm
    params = {**lirmm.parameters, 'vehicle.com': [0.012, -0.007, 0.031],
              'vehicle.mass': 81.5,
              'vehicle.inertia': [14.0, 12.5, 17.0, 0.3, -0.2, 0.1]}
    return model_from_parameters(params)


def test_pinocchio_reads_the_models_mass_com_inertia_and_frames(model):
    """Loaded with a free-flyer root: the body's mass, COM and inertia about the COM are the
    model's (`vehicle.*`); every cable attachment, thruster and the gripper is a frame at its
    place, each thruster's x axis along its thrust."""
    robot = pin.buildModelFromXML(urdf(model), pin.JointModelFreeFlyer())
    body = robot.inertias[1]
    assert body.mass == pytest.approx(model.vehicle.mass, rel=1e-9)
    np.testing.assert_allclose(body.lever, model.vehicle.com, atol=1e-9)
    np.testing.assert_allclose(body.inertia, model.vehicle.inertia, atol=1e-7)
    data = robot.createData()
    pin.framesForwardKinematics(robot, data, pin.neutral(robot))
    place = {f.name: data.oMf[k] for k, f in enumerate(robot.frames)}
    for cable, point in zip(model.cables.names, model.cables.attachments):
        np.testing.assert_allclose(place[f'{cable}_attachment'].translation, point, atol=1e-9)
    for name, position, direction in zip(model.thrusters.names, model.thrusters.positions,
                                         model.thrusters.directions):
        np.testing.assert_allclose(place[name].translation, position, atol=1e-9)
        np.testing.assert_allclose(place[name].rotation[:, 0], direction, atol=1e-8)
    np.testing.assert_allclose(place['gripper'].translation, model.vehicle.gripper, atol=1e-9)


def test_the_cli_writes_the_same_urdf(lirmm, tmp_path):
    out = tmp_path / 'hct_rov.urdf'
    proc = hct_rov('urdf', '--out', str(out))
    assert proc.returncode == 0, proc.stderr
    assert out.read_text() == urdf(lirmm) == hct_rov('urdf').stdout
