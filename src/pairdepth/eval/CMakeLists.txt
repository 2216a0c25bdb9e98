pairdepth_add_library(NAME eval
  SRCS metrics.cc evaluate.cc methods.cc report_tables.cc report.cc
  DEPS pairdepth_filters pairdepth_metrics pairdepth_dataset pairdepth_io pairdepth_util
       opencv_core opencv_imgproc opencv_imgcodecs)

pairdepth_add_test(FOLDER eval NAME metrics_test SRCS metrics_test.cc DEPS pairdepth_eval)
pairdepth_add_test(FOLDER eval NAME evaluate_test SRCS evaluate_test.cc DEPS pairdepth_eval)
pairdepth_add_test(FOLDER eval NAME report_test SRCS report_test.cc DEPS pairdepth_eval)
