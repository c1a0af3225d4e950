# Baumer OM20/OM30 over Modbus RTU: FC04 input registers 200..204.
name: baumer-om30-modbus
kind: point
description: Baumer OM30 laser distance sensor, Modbus RTU, distance as float32 (mm), low word first
source: "Baumer OM20/OM30 Modbus manual: input registers 200 quality, 201 outputs, 202-203 distance float32 low word first (0x7C37, 0x428B = 69.743 mm), 204 rate Hz"
zero_offset_m: 0.0
range_m: [0.03, 0.25]
link:
  transport: modbus_rtu
  baudrate: 57600
  bytesize: 8
  parity: E
  stopbits: 1
  reply_timeout_s: 0.2
  default_device_id: 1
protocol:
  format: modbus_point
  table: input
  address: 200
  count: 5
  value: {offset: 2, type: float32, word_order: little}
  unit_m: 0.001
  quality:
    value: {offset: 0, type: uint16}
    no_point_values: [0]          # quality 0: no valid measurement (no target in range)
    ok_value: 1
  no_point_nan: true
  codes:
    "1": "illegal function"
    "2": "illegal data address"
    "3": "illegal data value"
    "4": "server device failure"
    "6": "server device busy"
    "11": "gateway target device failed to respond"
emulator:
  distance_m: 0.0697
  noise_m: 2.0e-6
  error_code: "4"
