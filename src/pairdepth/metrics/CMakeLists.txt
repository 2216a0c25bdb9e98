# The per-frame depth error shared by the filter search, the trainers' validation and the
# evaluation (OpenCV core only, so none of them links another's dependencies for it).
pairdepth_add_library(NAME metrics SRCS depth_error.cc DEPS pairdepth_util opencv_core)

pairdepth_add_test(FOLDER metrics NAME depth_error_test SRCS depth_error_test.cc DEPS pairdepth_metrics)
