# Camera mounts on the soft drone, body frame FLU (x forward, y left, z up).
# Each mount is T_body_camera: position of the camera in the body frame and its
# attitude as (yaw about body z, then pitch down). The optical frame follows.
cameras:
  front:                 # D455, perception (paper: 8 cm forward, pitched 35 deg down)
    intrinsics: cameras/d455_color.yaml
    position_m: [0.08, 0.0, 0.0]
    yaw_deg: 0.0
    pitch_down_deg: 35.0
  rear:                  # T265, VIO (paper: 8 cm back, facing backwards, pitched 35 deg down)
    intrinsics: null
    position_m: [-0.08, 0.0, 0.0]
    yaw_deg: 180.0
    pitch_down_deg: 35.0
gripper:                 # paper, Supplementary Text S1
  effective_longitudinal_length_m: 0.234
  lateral_interior_width_m: 0.098
  vertical_span_m: 0.152
