"""The fly stage: onboard grasp missions (perception, planning, control, vehicles, gripper)."""
