# A stripe sensor whose Modbus TCP output is a configured block of N (x, z) pairs
# (the shape of LMI Gocator and Baumer OX measurement outputs): x then z per pair, int32
# big-endian in micrometres, INT32_MIN marking an invalid point.
name: modbus-tcp-stripe
kind: stripe
description: Laser stripe sensor, Modbus TCP holding registers 1000.., 16 (x, z) pairs as int32 um
source: "Gocator Modbus TCP: holding registers 1000-1998, int32 big-endian x1000; pair block configured on the sensor"
zero_offset_m: 0.0
range_m: [0.10, 0.30]
link:
  transport: modbus_tcp
  reply_timeout_s: 0.2
  default_device_id: 1
protocol:
  format: modbus_stripe
  table: holding
  address: 1000
  pairs: 16
  type: int32
  word_order: big
  unit_m: 1.0e-6
  invalid: [-2147483648]
  codes:
    "1": "illegal function"
    "2": "illegal data address"
    "3": "illegal data value"
    "4": "server device failure"
    "6": "server device busy"
    "11": "gateway target device failed to respond"
emulator:
  distance_m: 0.2
  noise_m: 5.0e-6
  stripe_points: 16
  stripe_width_m: 0.04
  error_code: "4"
