"""Cable and thruster kinematics: hand-worked numbers, Jacobians, invariances."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hct_rov_control.kinematics import (cable_geometry, length_jacobian, pose_to_se3, rotation,
                                        rpy_from_rotation, se3_to_pose, wrench_matrices)
from hct_rov_control.model import model_from_parameters, read_parameters_file

from conftest import REPO

RNG = np.random.default_rng(7)


def simple_model(**overrides):
    """Two cables straight up from a unit cube's top corners; four planar thrusters + two."""
    params = read_parameters_file(REPO / 'config' / 'lirmm_pool.yaml')
    params.update({
        'cables.names': ['left', 'right'],
        'cables.anchors': [-1.0, 0.0, 3.0, 1.0, 0.0, 3.0],
        'cables.attachments': [-1.0, 0.0, 1.0, 1.0, 0.0, 1.0],
        'thrusters.names': ['x', 'y', 'z', 'roll', 'pitch', 'yaw'],
        'thrusters.positions': [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1, 0, 0],
        'thrusters.directions': [1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 0, 1, 0],
    })
    params.update(overrides)
    return model_from_parameters(params)


def random_pose():
    return np.concatenate([RNG.uniform([0.5, 0.5, 0.2], [2.7, 3.9, 1.0]),
                           RNG.uniform(-0.4, 0.4, 2), RNG.uniform(-np.pi, np.pi, 1)])


def test_hand_worked_lengths_and_units():
    model = simple_model()
    geometry = cable_geometry(model, np.zeros(6))
    np.testing.assert_allclose(geometry.lengths, [2.0, 2.0])
    np.testing.assert_allclose(geometry.units, [[0, 0, 1], [0, 0, 1]])
    # Raised 0.5 m and yawed 90 deg: attachments move to (0, -1, 1.5) and (0, 1, 1.5).
    geometry = cable_geometry(model, [0, 0, 0.5, 0, 0, np.pi / 2])
    d = np.array([[-1.0, 1.0, 1.5], [1.0, -1.0, 1.5]])
    np.testing.assert_allclose(geometry.lengths, np.linalg.norm(d, axis=1))
    np.testing.assert_allclose(geometry.units, d / np.linalg.norm(d, axis=1)[:, None])


def test_hand_worked_wrench_matrices():
    model = simple_model()
    _, W_c, W_t = wrench_matrices(model, np.zeros(6))
    # Cable at (-1, 0, 1) pulling up: force +z, moment r x f = (0, 1, 0)... (-1,0,1)x(0,0,1).
    np.testing.assert_allclose(W_c[:, 0], [0, 0, 1, 0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(W_c[:, 1], [0, 0, 1, 0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(W_t[:3, 0], [1, 0, 0])
    # Thruster 'roll' at (0, 1, 0) pushing +z makes a +x moment.
    np.testing.assert_allclose(W_t[:, 3], [0, 0, 1, 1, 0, 0], atol=1e-12)
    # Yawed by 90 deg, the surge thruster pushes along world +y.
    _, _, W_t = wrench_matrices(model, [0, 0, 0, 0, 0, np.pi / 2])
    np.testing.assert_allclose(W_t[:3, 0], [0, 1, 0], atol=1e-12)


def test_lirmm_home_lengths(lirmm):
    geometry = cable_geometry(lirmm, lirmm.home)
    np.testing.assert_allclose(geometry.lengths, [3.0588, 3.0588, 3.0576, 3.0576], atol=2e-4)
    # At home yaw each attachment points horizontally at its anchor (ARCHITECTURE.md §2).
    R = rotation(lirmm.home[3:])
    for i in range(lirmm.m):
        to_anchor = lirmm.cables.anchors[i, :2] - lirmm.home[:2]
        lever = (R @ lirmm.cables.attachments[i])[:2]
        cos = to_anchor @ lever / np.linalg.norm(to_anchor) / np.linalg.norm(lever)
        assert cos == pytest.approx(1.0, abs=1e-4)


@pytest.mark.parametrize('trial', range(20))
def test_length_jacobian_matches_finite_differences(lirmm, trial):
    pose = random_pose()
    J = length_jacobian(lirmm, pose)
    h = 1e-6
    J_fd = np.empty_like(J)
    for k in range(6):
        dp = np.zeros(6)
        dp[k] = h
        J_fd[:, k] = (cable_geometry(lirmm, pose + dp).lengths
                      - cable_geometry(lirmm, pose - dp).lengths) / (2 * h)
    np.testing.assert_allclose(J, J_fd, atol=1e-8)


@pytest.mark.parametrize('trial', range(10))
def test_wrench_matrices_match_the_cross_product_definition(lirmm, trial):
    pose = random_pose()
    geometry, W_c, W_t = wrench_matrices(lirmm, pose)
    R = rotation(pose[3:])
    for i in range(lirmm.m):
        b = pose[:3] + R @ lirmm.cables.attachments[i]
        u = (lirmm.cables.anchors[i] - b) / np.linalg.norm(lirmm.cables.anchors[i] - b)
        np.testing.assert_allclose(W_c[:, i], np.r_[u, np.cross(b - pose[:3], u)], atol=1e-12)
    for j in range(lirmm.p):
        v = R @ lirmm.thrusters.directions[j]
        c = R @ lirmm.thrusters.positions[j]
        np.testing.assert_allclose(W_t[:, j], np.r_[v, np.cross(c, v)], atol=1e-12)


def test_translating_anchors_and_pose_together_changes_nothing(lirmm):
    pose = random_pose()
    shift = np.array([10.0, -3.0, 2.5])
    params = dict(lirmm.parameters)
    params['cables.anchors'] = (lirmm.cables.anchors + shift).ravel().tolist()
    moved = model_from_parameters(params)
    g0, Wc0, Wt0 = wrench_matrices(lirmm, pose)
    g1, Wc1, Wt1 = wrench_matrices(moved, pose + np.r_[shift, 0, 0, 0])
    np.testing.assert_allclose(g1.lengths, g0.lengths, atol=1e-12)
    np.testing.assert_allclose(Wc1, Wc0, atol=1e-12)
    np.testing.assert_allclose(Wt1, Wt0, atol=1e-12)


def test_rotating_the_world_about_z_rotates_the_wrenches(lirmm):
    pose = random_pose()
    angle = 0.7
    Rz = rotation([0, 0, angle])
    params = dict(lirmm.parameters)
    params['cables.anchors'] = (lirmm.cables.anchors @ Rz.T).ravel().tolist()
    turned = model_from_parameters(params)
    pose_t = np.r_[Rz @ pose[:3], pose[3:5], pose[5] + angle]
    g0, Wc0, Wt0 = wrench_matrices(lirmm, pose)
    g1, Wc1, Wt1 = wrench_matrices(turned, pose_t)
    np.testing.assert_allclose(g1.lengths, g0.lengths, atol=1e-12)
    blk = np.kron(np.eye(2), Rz)
    np.testing.assert_allclose(Wc1, blk @ Wc0, atol=1e-12)
    np.testing.assert_allclose(Wt1, blk @ Wt0, atol=1e-12)


def test_se3_round_trip():
    pose = np.array([1.0, 2.0, 0.5, 0.3, -0.2, 2.9])
    np.testing.assert_allclose(se3_to_pose(pose_to_se3(pose)), pose, atol=1e-12)
    np.testing.assert_allclose(rpy_from_rotation(rotation(pose[3:])), pose[3:], atol=1e-12)
    # R = Rz(yaw) Ry(pitch) Rx(roll), as the paper writes it.
    r, p, y = pose[3:]
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    np.testing.assert_allclose(rotation(pose[3:]), Rz @ Ry @ Rx, atol=1e-12)


def test_lirmm_thrusters_alone_span_every_wrench_axis(lirmm):
    _, _, W_t = wrench_matrices(lirmm, lirmm.home)
    assert np.linalg.matrix_rank(W_t) == 6


def test_the_compiled_wrench_matrix_refuses_a_wrongly_shaped_output(lirmm):
    """The compiled core writes W in place: a W of the wrong width is refused with the width
    it needs, and one it cannot write in place (Fortran order, strided, read-only) is refused,
    not silently copied and left stale."""
    from hct_rov_control.kinematics import fill_wrench_matrix_at
    with pytest.raises(ValueError, match=r'W: expected 6 x \(m \+ p\) = 6 x 12'):
        fill_wrench_matrix_at(lirmm, np.zeros(3), np.eye(3), np.empty((6, 11)))
    read_only = np.empty((6, 12))
    read_only.setflags(write=False)
    for unwritable in (np.empty((6, 12), order='F'), np.empty((6, 24))[:, ::2], read_only):
        with pytest.raises(TypeError):
            fill_wrench_matrix_at(lirmm, np.zeros(3), np.eye(3), unwritable)
    W = np.empty((6, 12))
    lengths = fill_wrench_matrix_at(lirmm, lirmm.home[:3], rotation(lirmm.home[3:]), W)
    _, W_c, W_t = wrench_matrices(lirmm, lirmm.home)
    np.testing.assert_array_equal(W, np.hstack([W_c, W_t]))
    np.testing.assert_allclose(lengths, cable_geometry(lirmm, lirmm.home).lengths)


@pytest.mark.parametrize('trial', range(10))
def test_the_actuator_wrench_is_the_wrench_matrix_times_the_forces(lirmm, trial):
    from hct_rov_control.kinematics import actuator_wrench_at
    pose = random_pose()
    _, W_c, W_t = wrench_matrices(lirmm, pose)
    t, f = RNG.uniform(0, 900, lirmm.m), RNG.uniform(-40, 50, lirmm.p)
    np.testing.assert_allclose(actuator_wrench_at(lirmm, pose[:3], rotation(pose[3:]), t, f),
                               W_c @ t + W_t @ f, rtol=1e-12, atol=1e-9)


def test_the_compiled_calls_read_any_layout_and_lists_alike(lirmm):
    """The bindings map a float64 array of their Ref's layout from the array's fields
    (native/arrays.hpp) and give anything else to pybind11's caster: a C-order rotation, lists,
    a strided view, a read-only array, another byte order, integers and a column give the
    bits of the mapped arrays."""
    from hct_rov_control.kinematics import actuator_wrench_at
    pose = random_pose()
    R = rotation(pose[3:])
    t, f = np.round(RNG.uniform(0, 900, lirmm.m)), RNG.uniform(-40, 50, lirmm.p)
    expected = actuator_wrench_at(lirmm, pose[:3], np.asfortranarray(R), t, f)
    strided = np.zeros(2 * lirmm.m)
    strided[::2] = t
    read_only = t.copy()
    read_only.setflags(write=False)
    for p, R_in, t_in in ((pose[:3], np.ascontiguousarray(R), t),
                          (pose[:3].tolist(), R.tolist(), t.tolist()),
                          (pose[:3], R, strided[::2]), (pose[:3], R, read_only),
                          (pose[:3].astype('>f8'), R.astype('>f8'), t.astype('>f8')),
                          (pose[:3], R, t.astype(np.int64)), (pose[:3], R, t.reshape(-1, 1))):
        np.testing.assert_array_equal(actuator_wrench_at(lirmm, p, R_in, t_in, f), expected)


def test_the_actuator_wrench_names_a_wrongly_sized_input(lirmm):
    from hct_rov_control.kinematics import actuator_wrench_at
    R, p = rotation(lirmm.home[3:]), lirmm.home[:3]
    with pytest.raises(ValueError, match='tensions: expected 4 values'):
        actuator_wrench_at(lirmm, p, R, np.zeros(3), np.zeros(8))
    with pytest.raises(ValueError, match='thrusts: expected 8 values'):
        actuator_wrench_at(lirmm, p, R, np.zeros(4), np.zeros(9))


@pytest.mark.parametrize('size', [1, 3, 16, 17, 24, 64, 65, 200])  # (16|17: list|dot)
def test_all_finite_finds_any_nan_or_infinity(size):
    from hct_rov_control.kinematics import all_finite
    x = RNG.normal(0, 1e300, size)  # large values: their products must not overflow the check
    assert all_finite(x)
    for bad in (np.nan, np.inf, -np.inf):
        for k in {0, size // 2, size - 1}:
            y = x.copy()
            y[k] = bad
            assert not all_finite(y), (bad, k)
    assert all_finite(np.zeros(0))


def test_finite_or_takes_the_fallback_only_where_a_value_is_not_finite():
    from hct_rov_control.kinematics import finite_or
    values = np.arange(36.0).reshape(6, 6)
    assert finite_or(values, 1e6) is values  # every value finite: the array itself
    bad = values.copy()
    bad[1, 2], bad[4, 4] = np.nan, -np.inf
    out = finite_or(bad, 1e6)
    expected = values.copy()
    expected[1, 2] = expected[4, 4] = 1e6
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(finite_or([1.0, np.nan, 3.0], np.array([7.0, 8.0, 9.0])),
                                  [1.0, 8.0, 3.0])


def test_a_placement_is_pinocchios_se3_of_copies():
    from hct_rov_control.kinematics import placement
    R, p = np.asfortranarray(rotation(np.r_[0.3, -0.2, 1.1])), np.r_[1.0, 2.5, 0.4]
    oMb = placement(R, p)
    np.testing.assert_array_equal(oMb.homogeneous, pin.SE3(R, p).homogeneous)
    R[0, 0], p[0] = 7.0, 7.0  # kept copies: the placement does not move with its inputs
    assert oMb.rotation[0, 0] != 7.0 and oMb.translation[0] == 1.0
    assert placement(np.eye(3), np.zeros(3)) == pin.SE3.Identity()
    with pytest.raises(TypeError):  # as pin.SE3 refuses it
        placement(np.eye(2), np.zeros(3))

