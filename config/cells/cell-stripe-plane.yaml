# A laser stripe sensor standing in the cell, looking up; the UR5e holds a flat plate on its
# flange and shows it to the sensor. The unknown is T_base_sensor; the plate is given in the
# flange frame. Metres and radians; poses are UR [x, y, z, rx, ry, rz].
name: cell-stripe-plane
mount: cell
robot:
  driver: sim
  model: UR5e
  repeatability_m: 3.0e-5
  repeatability_rad: 2.0e-5
sensor:
  kind: stripe
  driver: sim
  noise_m: 1.0e-5
  range_m: [0.15, 0.40]       # depth along the sensor's z axis
  fov_deg: 30.0
  points: 30
reference:                     # CAD guess, flange frame: plate face 60 mm in front of the flange
  kind: plane
  normal: [0.0, 0.0, 1.0]
  offset: 0.060
tool:
  initial: [0.35, -0.35, 0.05, 0.0, 0.0, 0.0]       # T_base_sensor from the cell layout, looking up
home:
  q: [2.0835, -1.571, 1.8497, -1.8495, -1.5708, 0.5127]   # flange at (0.35, -0.35, 0.38), down
limits:
  workspace: {min: [-0.6, -0.9, 0.15], max: [0.7, 0.0, 0.8]}
  min_singularity: 0.03
plan:
  poses: 30
  candidates: 2000
  tilt_deg: 50.0
  roll_deg: 90.0
  standoff_m: 0.04
simulation:
  seed: 3
  sensor_pose: [0.3527, -0.3481, 0.0534, 0.021, -0.014, 0.03]
  reference: {kind: plane, normal: [0.004, -0.002, 1.0], offset: 0.0612}
  spike_rate: 0.002
  dropout_rate: 0.01
  quantum_m: 1.0e-6
