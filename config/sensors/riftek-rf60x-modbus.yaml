# RIFTEK RF602/RF603 (also sold as Acuity AR100) over Modbus RTU: input registers 1..6.
name: riftek-rf60x-modbus
kind: point
description: RIFTEK RF603 (base 30 mm, range 50 mm), Modbus RTU, scaled 14-bit value
source: "RIFTEK RF60x / Acuity AR100 Modbus manual: input registers 1-6 type, firmware, serial, base, range, value; mm = value * range / 16384"
zero_offset_m: 0.030          # the base distance (register 4, mm): the start of the range
range_m: [0.030, 0.080]
link:
  transport: modbus_rtu
  baudrate: 9600
  bytesize: 8
  parity: N
  stopbits: 1
  reply_timeout_s: 0.3
  default_device_id: 1
protocol:
  format: modbus_point
  table: input
  address: 1
  count: 6
  value: {offset: 5, type: uint16}
  unit_m: 0.001
  scale:
    value: {offset: 4, type: uint16}   # range, mm
    divisor: 16384
  no_point_nan: false
  max_raw: 16384                # above full scale: no object in range
  constants:                    # what the emulator reports: type, firmware, serial, base (mm)
    0: 603
    1: 0x0102
    2: 12345
    3: 30
  codes:
    "1": "illegal function"
    "2": "illegal data address"
    "3": "illegal data value"
    "4": "server device failure"
    "6": "server device busy"
    "11": "gateway target device failed to respond"
emulator:
  distance_m: 0.055
  noise_m: 5.0e-6
  error_code: "4"
