# Panasonic HL-G1 laser displacement sensor, MEWTOCOL-style ASCII over RS-422/485.
# The station number is the device id (01 by default); "**" in place of the BCC skips it.
name: panasonic-hl-g1
kind: point
description: Panasonic HL-G103 (30 +/- 5 mm) over RS-485, RMD read of the measured value
source: "Panasonic HL-G1 communication manual: %01#RMD** -> %01$RMD+0025000** (1e-4 mm), BCC = XOR; error codes MEWTOCOL-style (check your unit's manual)"
zero_offset_m: 0.030
range_m: [0.025, 0.035]
link:
  transport: serial
  baudrate: 38400
  bytesize: 8
  parity: N
  stopbits: 1
  reply_timeout_s: 0.25
  default_device_id: 1
protocol:
  format: ascii
  request: "%{device_id}#RMD**\r"
  terminator: "\r"
  reply: '%{device_id}\$RMD(?P<value>[+-]\d{7}|[+-]F{7})(?P<bcc>[0-9A-F]{2}|\*\*)'
  number: '[+-]\d{7}'
  unit_m: 1.0e-7
  digits: 7
  decimals: 0
  no_point: ['[+-]F{7}']        # alarm: no measurable object
  checksum:
    kind: xor_hex
    wildcard: "**"
  error:
    pattern: '%{device_id}!(?P<code>\d{2})(?:[0-9A-F]{2}|\*\*)'
    codes:
      "40": "BCC error"
      "41": "format error"
      "42": "command not supported"
      "60": "parameter error"
      "61": "data error"
      "65": "sensor head error (laser off or head not connected)"
  device_id_format: "02d"
  reply_template: "%{device_id}$RMD{value}{bcc}"
  error_template: "%{device_id}!{code}{bcc}"
  no_point_text: "+FFFFFFF"
emulator:
  distance_m: 0.031
  noise_m: 1.0e-6
  error_code: "65"
