# Cardboard box target (paper: 115 g, 10 keypoints). Frame as medkit.yaml.
name: box
mass_kg: 0.115            # paper, Materials and Methods
shape: box
dimensions_m: [0.12, 0.16, 0.10]   # approximate
grasp_axis: [1.0, 0.0, 0.0]
# half a turn about z maps the corners onto each other; the front label does not tell the ends apart at the
# detector's scale (softdrone_core/symmetry.py)
symmetry_yaw_deg: [180]
color_rgb: [176, 130, 80]
keypoints:
  - {name: bottom_front_left,  p_m: [ 0.06,  0.08, 0.00]}
  - {name: bottom_front_right, p_m: [ 0.06, -0.08, 0.00]}
  - {name: bottom_back_left,   p_m: [-0.06,  0.08, 0.00]}
  - {name: bottom_back_right,  p_m: [-0.06, -0.08, 0.00]}
  - {name: top_front_left,     p_m: [ 0.06,  0.08, 0.10]}
  - {name: top_front_right,    p_m: [ 0.06, -0.08, 0.10]}
  - {name: top_back_left,      p_m: [-0.06,  0.08, 0.10]}
  - {name: top_back_right,     p_m: [-0.06, -0.08, 0.10]}
  - {name: top_center,         p_m: [ 0.00,  0.00, 0.10]}
  - {name: front_center,       p_m: [ 0.06,  0.00, 0.05]}
skeleton:
  - [bottom_front_left, bottom_front_right]
  - [bottom_front_right, bottom_back_right]
  - [bottom_back_right, bottom_back_left]
  - [bottom_back_left, bottom_front_left]
  - [top_front_left, top_front_right]
  - [top_front_right, top_back_right]
  - [top_back_right, top_back_left]
  - [top_back_left, top_front_left]
  - [bottom_front_left, top_front_left]
  - [bottom_front_right, top_front_right]
  - [bottom_back_left, top_back_left]
  - [bottom_back_right, top_back_right]
