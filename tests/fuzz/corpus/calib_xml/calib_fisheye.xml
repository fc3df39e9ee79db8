<?xml version="1.0"?>
<opencv_storage>
<image_width>1280</image_width>
<image_height>800</image_height>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    400. 0. 640. 0. 400. 400. 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>1</rows>
  <cols>4</cols>
  <dt>d</dt>
  <data>
    -2.0e-02 1.0e-02 -3.0e-03 5.0e-04</data></distortion_coefficients>
<camera_model>"fisheye-equidistant"</camera_model>
</opencv_storage>
