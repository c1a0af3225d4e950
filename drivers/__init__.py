"""Device adapters: UR over RTDE, sensors over serial/Modbus, simulated and emulated devices."""
