# Keyence IL series amplifiers behind a DL-RS1A RS-232C communication unit.
# M0 returns one field per amplifier (ID 00, 01, ...); --device-id N reads the N-th (N=1: ID 00).
name: keyence-il-dlrs1a
kind: point
description: Keyence IL-065 head on an IL amplifier via DL-RS1A (RS-232C, M0 command)
source: "Keyence DL-RS1A manual: M0 command, ER,M0,nn error codes; IL-065 display format ±**.*** mm, reference distance 65 mm"
zero_offset_m: 0.065        # IL-065 reports the distance from its 65 mm reference point
range_m: [0.055, 0.105]
link:
  transport: serial
  baudrate: 9600
  bytesize: 8
  parity: N
  stopbits: 1
  reply_timeout_s: 0.25
  default_device_id: 1
protocol:
  format: ascii
  request: "M0\r\n"
  terminator: "\r\n"
  reply: 'M0,(?P<fields>[^,]+(?:,[^,]+)*)'
  separator: ","
  channel: device_id
  number: '[+-]\d{2}\.\d{3}'
  unit_m: 0.001
  digits: 5
  decimals: 3
  no_point: ['[+-]E+\.E+']      # "+EE.EEE": the amplifier reports an error (out of range)
  error:
    pattern: 'ER,M0,(?P<code>\d{2})'
    codes:
      "00": "invalid command"
      "20": "command length error"
      "21": "parameter count error"
      "22": "parameter error"
      "29": "communication error with the amplifiers"
      "65": "invalid amplifier ID"
  reply_template: "M0,{fields}"
  error_template: "ER,M0,{code}"
  no_point_text: "+EE.EEE"
emulator:
  distance_m: 0.07
  noise_m: 2.0e-6
  error_code: "29"
