# Dimetix DLS-A/DLS-C laser distance meter, ASCII protocol, module ID 0.
name: dimetix-dls
kind: point
description: Dimetix DLS laser distance meter (RS-232/422 ASCII, s0g distance measurement)
source: "Dimetix DLS-C technical reference: s0g -> g0g+00012345 (0.1 mm), g0@Ezzz error codes"
zero_offset_m: 0.0
range_m: [0.05, 65.0]
link:
  transport: serial
  baudrate: 19200
  bytesize: 7
  parity: E
  stopbits: 1
  reply_timeout_s: 0.3
  default_device_id: 0
protocol:
  format: ascii
  request: "s0g\r\n"
  terminator: "\r\n"
  reply: 'g0g(?P<value>[+-]\d{8})'
  number: '[+-]\d{8}'
  unit_m: 1.0e-4
  digits: 8
  decimals: 0
  error:
    pattern: 'g0@E(?P<code>\d{3})'
    codes:
      "203": "wrong syntax in command or prohibited parameter"
      "211": "sampling too fast"
      "212": "command not possible while tracking"
      "220": "communication error"
      "230": "distance value overflow (user configuration)"
      "234": "distance out of range"
      "252": "temperature too high"
      "253": "temperature too low"
      "254": "bad signal from target, measurement took too long"
      "255": "received signal too weak (no target)"
      "256": "received signal too strong"
      "258": "supply voltage too high"
      "259": "supply voltage too low"
      "260": "distance value cannot be calculated"
    no_point_codes: ["255", "234"]   # nothing in range: no point, not a failure
  reply_template: "g0g{value}"
  error_template: "g0@E{code}"
emulator:
  distance_m: 0.25
  noise_m: 5.0e-5
  error_code: "252"
  out_of_range_code: "255"
