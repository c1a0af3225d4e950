# RIFTEK RF602/RF603 (also sold as Acuity AR100) over RS-485 Modbus RTU.
# Source: RIFTEK "Laser Triangulation Sensors. RF602 Series", Revision 1.2.0 (28.01.2019).
name: riftek-rf60x-modbus
kind: point
description: RIFTEK RF603 (base 30 mm, range 50 mm), Modbus RTU 8E1, input registers 1-6, value scaled by the range register
source: "RIFTEK RF602 Series user manual, Revision 1.2.0 (2019-01-28); Acuity AR100 Operation Manual Rev 1.1 (2018) carries the same register table"
zero_offset_m: 0.0            # the base distance comes from input register 4
direction: 1
range_m: [0.030, 0.080]
link:
  transport: modbus_rtu
  baudrate: 9600
  bytesize: 8
  parity: E
  stopbits: 1
  reply_timeout_s: 0.3
  default_device_id: 1
  device_ids: [1, 127]
protocol:
  format: modbus_point
  table: input
  address: 1
  count: 6
  value: {offset: 5, type: uint16}
  unit_m: 0.001
  scale:
    value: {offset: 4, type: uint16}   # measurement range S, mm
    divisor: 16384
  base: {offset: 3, type: uint16}      # base distance, mm
  no_point_nan: false
  max_raw: 16384
  constants:                    # what the generic emulator reports: type, firmware, serial, base (mm)
    0: 603
    1: 40
    2: 12345
    3: 30
  codes:
    "1": "illegal function"
    "2": "illegal data address"
    "3": "illegal data value"
    "4": "server device failure"
    "6": "server device busy"
identity:
  - {name: model, table: input, address: 1, type: uint16}
  - {name: firmware, table: input, address: 2, type: uint16}
  - {name: serial, table: input, address: 3, type: uint16}
setup:
  - kind: riftek_write_parameter
    what: "switch the RS-232/RS-485 protocol to Modbus RTU (parameter 8Ah = 2), in the RIFTEK binary protocol"
    address: 0x8A
    value: 2
  - kind: modbus_check
    what: "Modbus answers: holding register 39 (protocol) reads 2"
    address: 39
    value: 2
  - kind: modbus_write
    what: "save the parameters to FLASH (holding register 40 = 0x00AA) so Modbus stays on after power-off"
    address: 40
    value: 0xAA
facts:
  - what: "serial frame: 1 start bit, 8 data bits, 1 even parity bit, 1 stop bit"
    source: "RF602 manual Rev 1.2.0, §11.3 'Serial data transmission format', p.11"
  - what: "input registers 1-6: device type, firmware version, serial number, base distance, measurement range, measured value (example 63, 40, 19999, 125, 500, 15894)"
    source: "RF602 manual Rev 1.2.0, §11.8.1 'Input Registers', p.18"
  - what: "mm = D * S / 4000h (D the value, S the range in mm); base and range in millimetres"
    source: "RF602 manual Rev 1.2.0, §11.7.7 'Notes', p.15"
  - what: "D * S / 4000h counts from the start of the measuring range, the base distance: the distance from the sensor is base + D * S / 4000h (the manual's example reads 2.066 mm on a sensor whose base is 80 mm, a distance inside its 50 mm range, not from its window)"
    unverified: "put a target at a known distance from the sensor's reference face: the reading must be that distance, not that less the base (30 mm on an RF603 30/50)"
  - what: "holding register 39 selects the RS protocol: 0 RIFTEK, 1 ASCII, 2 MODBUS RTU; 40 = 0x00AA saves to FLASH"
    source: "RF602 manual Rev 1.2.0, §11.8.2 'Holding Registers', p.19"
  - what: "the protocol is selected in parameter 8Ah (0 RIFTEK default, 1 ASCII, 2 MODBUS RTU): Modbus is off from the factory"
    source: "RF602 manual Rev 1.2.0, §11.7.6 parameter list, p.15"
  - what: "RIFTEK binary request: network address byte, then 80h | request code; message and answer bytes carry one tetrad each (80h | tetrad on requests, 80h | CNT<<4 | tetrad on answers), low tetrad first"
    source: "RF602 manual Rev 1.2.0, §11.6 examples, p.16; RF605 manual Rev 2.0 §13.1 request codes (01h identify, 02h read, 03h write, 04h store with AAh)"
  - what: "holding register 13 network address 1..128 (default 1); 14 baud rate in steps of 2400 (default 4 = 9600)"
    source: "RF602 manual Rev 1.2.0, §11.8.2, p.18"
  - what: "register numbers are the Modbus PDU addresses (register 1 is address 1, not 0)"
    unverified: "read input registers from address 1, count 6: the first must be the device type (e.g. 603), not the firmware version"
  - what: "a value above 16384 (4000h) means nothing in range"
    unverified: "remove the target: note the value of register 6 (cellcal takes above 4000h as saturated, no point)"
  - what: "the example in §11.6 names parameter code 05h but its bytes (82h 80h) encode 02h"
    unverified: "read parameter 8Ah with the RIFTEK protocol before switching and compare with the parametrization program"
  - what: "the new protocol takes effect at once, before the parameters are saved"
    unverified: "after writing 8Ah = 2, read holding register 39 over Modbus without a power cycle"
  - what: "direction: the value grows away from the head"
    unverified: "move a target toward the head: the distance must fall"
emulator:
  distance_m: 0.055
  noise_m: 5.0e-6
  error_code: "4"
  device: riftek
