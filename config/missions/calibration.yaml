# A calibration flight (docs/calibration.md): about three minutes that sweep the
# vehicle over the workspace, turned in yaw by up to 0.8 rad from home and tilted by up to
# 0.2 rad, holding each pose still for 1.5 s; a third of it with a weight of known mass hung
# at the gripper (payload_kg, in water), nearer home and less turned (where the capacity
# model holds it), so that the load cells read two levels of tension. From
# its bag `hct-rov calibrate` identifies the anchors, the attachments, the encoders'
# zero-offsets, the IMU's heading and the load cells' bias and scale. Every pose keeps the
# hull under water (the origin at most 0.55 m high, the surface at 1.0 m) and 0.2 m inside
# `workspace`. Poses [x, y, z, roll, pitch, yaw] in `pool` [m, rad].
name: calibration
payload_kg: 50.0
steps:
  - {goto: [1.6, 2.211, 0.55, 0.0, 0.0, -0.322645], duration: 6.0}
  - {goto: [0.6, 0.7, 0.55, 0.2, -0.1, 0.477], duration: 14.0}
  - {dwell: 1.5}
  - {goto: [2.6, 0.7, 0.15, -0.1, 0.2, -1.123], duration: 14.0}
  - {dwell: 1.5}
  - {goto: [2.6, 2.2, 0.55, 0.2, 0.1, 0.477], duration: 14.0}
  - {dwell: 1.5}
  - {goto: [2.6, 3.7, 0.15, -0.2, -0.1, -1.123], duration: 14.0}
  - {dwell: 1.5}
  - {goto: [1.6, 3.7, 0.55, 0.1, -0.2, 0.477], duration: 14.0}
  - {dwell: 1.5}
  - {goto: [0.6, 3.7, 0.15, -0.1, 0.2, -1.123], duration: 14.0}
  - {dwell: 1.5}
  - {goto: [0.6, 2.2, 0.55, -0.2, -0.1, 0.477], duration: 14.0}
  - {dwell: 1.5}
  - {goto: [1.6, 2.211, 0.35, 0.0, 0.0, -0.322645], duration: 10.0}
  - {event: attach_payload}
  - {goto: [1.3, 2.0, 0.45, 0.06, -0.06, 0.0], duration: 6.0}
  - {dwell: 1.5}
  - {goto: [1.9, 2.0, 0.25, -0.06, 0.06, -0.65], duration: 6.0}
  - {dwell: 1.5}
  - {goto: [1.9, 2.5, 0.45, 0.06, 0.06, 0.0], duration: 6.0}
  - {dwell: 1.5}
  - {goto: [1.3, 2.5, 0.25, -0.06, -0.06, -0.65], duration: 6.0}
  - {dwell: 1.5}
  - {goto: [1.6, 2.211, 0.35, 0.0, 0.0, -0.322645], duration: 6.0}
  - {event: detach_payload}
  - {goto: [1.6, 1.2, 0.15, 0.2, 0.2, -1.123], duration: 10.0}
  - {dwell: 1.5}
  - {goto: home, duration: 14.0}
