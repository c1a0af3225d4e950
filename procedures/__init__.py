"""Procedures (calibrate, verify, demo), the engine that runs them, and the assembled CLI."""
