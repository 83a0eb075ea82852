"""PX4 over MAVLink: the vehicle backend and a PX4-compatible simulated vehicle."""
