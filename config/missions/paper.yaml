# The paper's mission (Attia et al., CAMS 2024, section 3.2): from home, retrieve an object
# 1 m deeper and bring it home. Poses [x, y, z, roll, pitch, yaw] in `pool` [m, rad].
name: paper
# Mass in water of the object attached at the goal [kg]; `hct-rov scenario --payload` overrides.
payload_kg: 15.0
steps:
  - goto: [1.6, 2.211, 0.0, 0.0, 0.0, -0.322645]   # home lowered 1 m
    duration: 40.0
  - event: attach_payload
  - goto: home
    until: 80.0                                     # back home at t = 80 s
