find_package(Ceres REQUIRED)

pairdepth_add_library(NAME align
  SRCS features.cc motion_signal.cc extrinsic.cc align_context.cc rematch.cc aligner.cc aligner_io.cc rig.cc
  DEPS opencv_video pairdepth_alignment pairdepth_warp pairdepth_io pairdepth_geometry pairdepth_util Ceres::ceres
       opencv_core opencv_imgproc opencv_features2d opencv_calib3d)

pairdepth_add_test(FOLDER align NAME align_context_test SRCS align_context_test.cc DEPS pairdepth_align)
pairdepth_add_test(FOLDER align NAME features_test SRCS features_test.cc DEPS pairdepth_align)
pairdepth_add_test(FOLDER align NAME motion_signal_test SRCS motion_signal_test.cc DEPS pairdepth_align)
pairdepth_add_test(FOLDER align NAME extrinsic_test SRCS extrinsic_test.cc DEPS pairdepth_align)
pairdepth_add_test(FOLDER align NAME aligner_test SRCS aligner_test.cc DEPS pairdepth_align pairdepth_sim LABELS slow)
pairdepth_add_test(FOLDER align NAME rig_test SRCS rig_test.cc DEPS pairdepth_align pairdepth_sim LABELS slow)
