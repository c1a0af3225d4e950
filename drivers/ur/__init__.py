"""Universal Robots over RTDE (ur_rtde) and a loopback controller emulator.

Driver: ``robot.UrRobot`` (the ``cellcal.protocols.Robot``), built on ``ur_links.UrLinks``
(dashboard, RTDE receive/control, failures, the one reconnect); ``ur_status`` (safety words,
versions, models); ``pendant`` (write-back values and the ``set_tcp`` line).

Emulator (its own process: ``emulator.main``, ``cellcal emulate ur``): ``emu_controller``
(state, faults, truth), ``emu_arm`` (motion at finite speed), ``emu_script`` (ur_rtde's control
script register protocol), ``emu_rtde`` / ``emu_dashboard`` / ``emu_script_port`` (the three
servers), ``emu_net`` (TCP services), ``rtde_wire`` (framing and types); ``emu_client`` starts
it and talks to its control channel.
"""
