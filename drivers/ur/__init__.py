"""Universal Robots over RTDE (ur_rtde) and a loopback controller emulator."""
