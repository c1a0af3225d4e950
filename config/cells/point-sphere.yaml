# A laser distance sensor (one beam) on the flange of a UR5e, looking down at a 50 mm ball.
# Metres and radians; poses are UR [x, y, z, rx, ry, rz]. A single beam cannot tell a rotation
# about itself: the plan reports rotation about the sensor's z axis as unobservable.
name: point-sphere
mount: flange
robot:
  driver: sim
  model: UR5e
  repeatability_m: 3.0e-5
  repeatability_rad: 2.0e-5
sensor:
  kind: point
  driver: sim
  noise_m: 1.0e-5
  range_m: [0.08, 0.25]       # distance along the beam
reference:                     # CAD guess, base frame
  kind: sphere
  center: [-0.04, -0.55, 0.175]
  radius: 0.025
  radius_known: true
tool:
  initial: [0.040, 0.0, 0.070, 0.0, 0.0, 0.0]       # beam parallel to the flange axis
home:
  q: [1.326, -1.4596, 1.6268, -1.738, -1.5708, -0.2448]   # flange at (0.0, -0.55, 0.42), down
limits:
  workspace: {min: [-0.6, -0.9, 0.25], max: [0.6, -0.2, 0.8]}
  min_singularity: 0.03
plan:
  poses: 40
  candidates: 2000
  tilt_deg: 35.0
  roll_deg: 90.0
  standoff_m: 0.03
  target_std_mm: 0.08          # one beam, one number per pose: a looser goal than a stripe's
  target_std_deg: 0.03
simulation:
  seed: 2
  sensor_pose: [0.0425, -0.0018, 0.0716, 0.026, -0.017, 0.01]
  reference: {kind: sphere, center: [-0.0385, -0.5512, 0.1762], radius: 0.025, radius_known: true}
  spike_rate: 0.0
  dropout_rate: 0.0
  quantum_m: 1.0e-6
