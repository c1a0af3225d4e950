"""Sensors over serial (pyserial) and Modbus (pymodbus), driven by YAML profiles, and their emulators."""
