pairdepth_add_library(
    NAME warp SRCS warp.cc DEPS pairdepth_geometry pairdepth_util opencv_core opencv_imgproc)

    pairdepth_add_test(FOLDER warp NAME warp_test SRCS warp_test.cc DEPS pairdepth_warp)
