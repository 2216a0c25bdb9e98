pairdepth_add_library(
    NAME warp SRCS warp.cc optical_flow.cc
    DEPS pairdepth_geometry pairdepth_util opencv_core opencv_imgproc opencv_video)

    pairdepth_add_test(FOLDER warp NAME warp_test SRCS warp_test.cc DEPS pairdepth_warp)
    pairdepth_add_test(FOLDER warp NAME optical_flow_test SRCS optical_flow_test.cc DEPS pairdepth_warp)
