pairdepth_add_library(NAME filters
  SRCS filters.cc search.cc
  DEPS pairdepth_metrics pairdepth_util opencv_core opencv_imgproc opencv_ximgproc)

pairdepth_add_test(FOLDER filters NAME filters_test SRCS filters_test.cc DEPS pairdepth_filters)
pairdepth_add_test(FOLDER filters NAME search_test SRCS search_test.cc DEPS pairdepth_filters)
