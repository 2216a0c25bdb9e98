pairdepth_add_library(NAME sim
  SRCS scene.cc figure.cc textures.cc raycast.cc noise.cc noise_json.cc clock.cc simulator.cc surface.cc
  DEPS pairdepth_io pairdepth_geometry pairdepth_util opencv_core opencv_imgproc)

pairdepth_add_test(FOLDER sim NAME scene_test SRCS scene_test.cc DEPS pairdepth_sim opencv_features2d)
pairdepth_add_test(FOLDER sim NAME noise_test SRCS noise_test.cc DEPS pairdepth_sim)
pairdepth_add_test(FOLDER sim NAME clock_test SRCS clock_test.cc DEPS pairdepth_sim)
pairdepth_add_test(FOLDER sim NAME distributions_test SRCS distributions_test.cc DEPS pairdepth_sim)
pairdepth_add_test(FOLDER sim NAME simulator_test SRCS simulator_test.cc DEPS pairdepth_sim)
pairdepth_add_test(FOLDER sim NAME surface_test SRCS surface_test.cc DEPS pairdepth_sim)
