# alignment.json's record and frame matching Φ: what a reader of an alignment needs, without
# the solver (align/, Ceres) that finds it.
pairdepth_add_library(NAME alignment
  SRCS alignment.cc frame_matching.cc timeline.cc
  DEPS pairdepth_io pairdepth_geometry pairdepth_util)

pairdepth_add_test(FOLDER alignment NAME frame_matching_test SRCS frame_matching_test.cc DEPS pairdepth_alignment)
pairdepth_add_test(FOLDER alignment NAME timeline_test SRCS timeline_test.cc DEPS pairdepth_alignment)
