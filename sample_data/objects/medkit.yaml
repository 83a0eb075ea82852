# Med-kit target (paper: 148 g, 10 keypoints). Object frame: origin at the centre
# of the bottom face, x along the grasp axis (direction of flight at grasp), y
# lateral, z up. Box dimensions are approximate (measured off the paper's figures).
name: medkit
mass_kg: 0.148            # paper, Materials and Methods
shape: box
dimensions_m: [0.13, 0.20, 0.07]   # l1 (along grasp axis), l2 (lateral), height
grasp_axis: [1.0, 0.0, 0.0]
# half a turn about z maps the corners onto each other; the handle (front face) is a few pixels at the
# detector's scale, so a camera does not tell the ends apart (softdrone_core/symmetry.py)
symmetry_yaw_deg: [180]
color_rgb: [200, 30, 30]
keypoints:
  - {name: bottom_front_left,  p_m: [ 0.065,  0.10, 0.00]}
  - {name: bottom_front_right, p_m: [ 0.065, -0.10, 0.00]}
  - {name: bottom_back_left,   p_m: [-0.065,  0.10, 0.00]}
  - {name: bottom_back_right,  p_m: [-0.065, -0.10, 0.00]}
  - {name: top_front_left,     p_m: [ 0.065,  0.10, 0.07]}
  - {name: top_front_right,    p_m: [ 0.065, -0.10, 0.07]}
  - {name: top_back_left,      p_m: [-0.065,  0.10, 0.07]}
  - {name: top_back_right,     p_m: [-0.065, -0.10, 0.07]}
  - {name: cross_center,       p_m: [ 0.000,  0.00, 0.07]}
  - {name: handle_center,      p_m: [ 0.065,  0.00, 0.05]}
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
