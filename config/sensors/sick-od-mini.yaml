# SICK OD Mini Pro, RS-485 binary protocol: STX, data, ETX, BCC (XOR of the bytes between STX and ETX).
name: sick-od-mini
kind: point
description: SICK OD Mini Pro OD1-B035H15 (35 +/- 15 mm), RS-485 binary distance read
source: "SICK OD Mini Pro operating instructions: 02 43 B0 01 03 F2 -> 02 06 HI LO 03 BCC, NAK 02 15 err 00 03 BCC; 1 um per count for the B035 model; invalid-value and error code list as configured here"
zero_offset_m: 0.035          # the value is signed, relative to the centre of the range
range_m: [0.020, 0.050]
link:
  transport: serial
  baudrate: 38400
  bytesize: 8
  parity: N
  stopbits: 1
  reply_timeout_s: 0.2
  default_device_id: 1
protocol:
  format: binary
  request_hex: "02 43 B0 01 03 F2"
  frame:
    stx: 0x02
    etx: 0x03
    length: 6
    checksum: xor
    checksum_from: 1
  status_offset: 1
  ok_status: 0x06
  error_status: 0x15
  error_code_offset: 2
  value: {offset: 2, type: int16, byteorder: big}
  unit_m: 1.0e-6
  invalid: [32767, -32768]      # 0x7FFF / 0x8000: no object in range
  codes:
    "0x01": "command not defined"
    "0x02": "checksum error in the request"
    "0x03": "parameter out of range"
    "0x04": "laser off or sensor busy"
emulator:
  distance_m: 0.036
  noise_m: 2.0e-6
  error_code: "0x04"
