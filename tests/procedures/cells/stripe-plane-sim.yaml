# A simulated cell for the procedure tests: a stripe sensor on the flange of a UR5e, looking
# down at a plane. The simulation's truth differs from the first guess by a few mm and degrees.
name: test-stripe-plane
mount: flange
robot:
  driver: sim
  model: UR5e
  repeatability_m: 2.0e-5
  repeatability_rad: 1.0e-5
sensor:
  kind: stripe
  driver: sim
  noise_m: 1.0e-5
  range_m: [0.08, 0.4]
  fov_deg: 30
  points: 20
  timeout_s: 1.0
reference:
  kind: plane
  normal: [0.0, 0.0, 1.0]
  offset: 0.2
tool:
  initial: [0.01, -0.02, 0.08, 0.0, 0.0, 0.1]
home:
  q: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
limits:
  speed_m_s: 0.25
  accel_m_s2: 1.0
  workspace:
    min: [-0.85, -0.5, 0.25]
    max: [-0.15, 0.25, 0.8]
plan:
  poses: 20
  candidates: 1500
  tilt_deg: 35
  roll_deg: 60
  standoff_m: 0.04
  seed: 3
tolerances:
  position_std_mm: 0.1
  orientation_std_deg: 0.05
  rms_mm: 0.1
  verify_rms_mm: 0.05
  verify_max_mm: 0.2
  verify_poses: 8
simulation:
  seed: 7
  sensor_pose: [0.0125, -0.0185, 0.0815, 0.012, -0.008, 0.115]
  reference:
    kind: plane
    normal: [0.001, -0.002, 1.0]
    offset: 0.2013
