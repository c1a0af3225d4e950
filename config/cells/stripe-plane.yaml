# A laser stripe sensor (profile scanner) on the flange of a UR5e, looking down at a flat plate
# on the table. Metres and radians; poses are UR [x, y, z, rx, ry, rz].
name: stripe-plane
mount: flange
robot:
  driver: sim
  model: UR5e
  repeatability_m: 3.0e-5
  repeatability_rad: 2.0e-5
sensor:
  kind: stripe
  driver: sim
  noise_m: 1.0e-5
  range_m: [0.12, 0.35]       # depth along the sensor's z axis
  fov_deg: 30.0
  points: 30
reference:                     # CAD guess, base frame: the plate top at z = 0.20 m
  kind: plane
  normal: [0.0, 0.0, 1.0]
  offset: 0.20
tool:
  initial: [0.0, 0.060, 0.085, 0.1745, 0.0, 0.0]   # bracket drawing: 85 mm down, tilted 10 deg
home:
  q: [1.5099, -1.4498, 1.411, -1.532, -1.5708, -0.0609]   # flange at (0.10, -0.55, 0.50), down
limits:
  workspace: {min: [-0.6, -0.9, 0.25], max: [0.6, -0.2, 0.8]}
  min_singularity: 0.03
plan:
  poses: 20
  candidates: 2000
  tilt_deg: 50.0
  roll_deg: 90.0
  standoff_m: 0.04
simulation:                    # the truth of the simulated cell: a few mm / degrees off the CAD
  seed: 1
  sensor_pose: [0.0023, 0.0628, 0.0817, 0.2094, -0.0175, 0.0262]
  reference: {kind: plane, normal: [0.002, -0.003, 1.0], offset: 0.2012}
  spike_rate: 0.002
  dropout_rate: 0.01
  quantum_m: 1.0e-6
