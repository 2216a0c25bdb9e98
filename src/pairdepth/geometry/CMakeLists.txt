pairdepth_add_library(NAME geometry
  SRCS camera.cc rigid3d.cc mesh.cc
  DEPS pairdepth_util Eigen3::Eigen)

# opencv_calib3d only for the cross-check of Distort against cv::projectPoints.
pairdepth_add_test(FOLDER geometry NAME camera_test SRCS camera_test.cc
                   DEPS pairdepth_geometry opencv_calib3d)
pairdepth_add_test(FOLDER geometry NAME rigid3d_test SRCS rigid3d_test.cc DEPS pairdepth_geometry)
pairdepth_add_test(FOLDER geometry NAME mesh_test SRCS mesh_test.cc DEPS pairdepth_geometry)
