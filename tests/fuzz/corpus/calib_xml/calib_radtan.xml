<?xml version="1.0"?>
<opencv_storage>
<image_width>640</image_width>
<image_height>480</image_height>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    6.0050000000000000e+02 0. 3.2000000000000000e+02 0.
    6.0125000000000000e+02 2.4000000000000000e+02 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>5</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    -2.0000000000000001e-01 5.0000000000000003e-02 1.0000000000000000e-03
    -1.0000000000000000e-03 0.</data></distortion_coefficients>
</opencv_storage>
