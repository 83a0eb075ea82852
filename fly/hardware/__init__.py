"""Hardware backends of the flight interfaces: gripper board (serial, GPIO) and cameras (RealSense, bag replay)."""
