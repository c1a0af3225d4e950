# Micro-Epsilon optoNCDT 1420 (ILD1420-10) laser triangulation sensor, RS-422: the sensor streams
# its values (3 bytes each, 8N1, 921.6 kBd); commands are ASCII (not used to read).
name: me-optoncdt1420
kind: point
description: Micro-Epsilon optoNCDT ILD1420-10 (SMR 20 mm, MR 10 mm), RS-422 binary value stream
source: "Micro-Epsilon Operating Instructions optoNCDT 1420, §7.5.2.1 'Values, Ranges' p.65 and §8 'Digital Interfaces RS422' p.84"
zero_offset_m: 0.0
direction: 1
range_m: [0.020, 0.030]            # the measuring range: a reading in the start or end reserve (x < 643 or > 64877) is no point
link:
  transport: serial
  baudrate: 921600
  bytesize: 8
  parity: N
  stopbits: 1
  reply_timeout_s: 0.25
  default_device_id: 1
protocol:
  format: me_stream
  range_mm: 10.0
  start_m: 0.020
  scale_num: 102
  scale_den: 65520
  max_valid: 65520
  no_point_values: [262075]
  codes:
    "262076": "too much data for the output (run-time error)"
facts:
  - what: "RS-422, factory baud rate 921.6 kBd, 8 data bits, no parity, 1 stop bit; values binary, commands ASCII"
    source: "optoNCDT 1420 operating instructions §8.1, p.84"
  - what: "each value is three bytes, L-byte 00 D5-D0, M-byte 01 D11-D6, H-byte 10 D15-D12 (error values use 18 bits), sent L, M, H"
    source: "optoNCDT 1420 operating instructions §8.2 'Measurement Data Format', p.84"
  - what: "distance without mastering: d [mm] = (102/65520 * x - 1) * MR / 100, x in [0, 65520]; [643, 64877] is the measuring range, below and above the start and end reserves"
    source: "optoNCDT 1420 operating instructions §7.5.2.1 'Values, Ranges', p.65"
  - what: "d is measured from the start of the measuring range (SMR); ILD1420-10: SMR 20 mm, MR 10 mm"
    unverified: "put a gauge block at the start of the range: x must read about 643 (d = 0)"
  - what: "the error values (x > 65520): 262075 no target, 262076 output run-time error"
    unverified: "remove the target and log the 18-bit value; compare with the error table of your manual edition"
  - what: "bit 6 of the H-byte marks additional output values (the 1st output value has it 0)"
    unverified: "with only the distance selected for output, every H-byte must start 10"
  - what: "direction: the distance grows away from the head"
    unverified: "move a target toward the head: the distance must fall"
emulator:
  distance_m: 0.025
  noise_m: 1.0e-6
  error_code: "262076"
  device: me_ild1420
