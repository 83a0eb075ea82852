# Placeholder until `softdrone fly gripper optimize` writes the FEM-optimised angles.
schema: softdrone.gripper_states/1
drum_radius_m: 0.01
states:
  closed:      {front_winch_rad: 0.0, rear_winch_rad: 0.0}
  observation: {front_winch_rad: 1.5, rear_winch_rad: 1.5}
  pre_grasp:   {front_winch_rad: 3.0, rear_winch_rad: 1.5}
