# SICK Profiler 2 over RS-485: STX, LEN (words over command + data), command (2 bytes), data,
# ETX, BCC (XOR over LEN..data). Command 0x0002 reads the profile in chunks of up to 126
# points; each point is X and Z (the manual's Y: the distance) as int16 micrometres, 0x7FFF invalid.
name: sick-profiler2
kind: stripe
description: SICK Profiler 2 laser stripe sensor, chunked profile read over RS-485
source: "SICK Profiler 2 manual: frame STX, length in words, command, data, ETX, XOR; command 0x0002 in chunks of up to 126 points, int16 um, 0x7FFF invalid; request/reply data layout (start index; total, start, points) and error codes as configured here"
zero_offset_m: 0.2            # Z is reported relative to the 200 mm centre of the range
range_m: [0.170, 0.230]
link:
  transport: serial
  baudrate: 115200
  bytesize: 8
  parity: N
  stopbits: 1
  reply_timeout_s: 0.25
  default_device_id: 1
protocol:
  format: binary_chunked
  frame:
    stx: 0x02
    etx: 0x03
    length_offset: 1
    length_unit: 2
    length_overhead: 4
    checksum: xor
    checksum_from: 1
    max_length: 520
  command: 0x0002
  error_flag: 0x8000
  max_points_per_chunk: 126
  byteorder: big
  unit_m: 1.0e-6
  invalid: 32767
  codes:
    "0x0001": "unknown command"
    "0x0002": "start index beyond the profile"
    "0x0003": "no profile available (laser off)"
emulator:
  distance_m: 0.2
  noise_m: 5.0e-6
  stripe_points: 300
  stripe_width_m: 0.05
  error_code: "0x0003"
