add_executable(pairdepth main.cc options.cc output.cc command_info.cc command_convert.cc command_simulate.cc command_align.cc
               command_build_dataset.cc)
target_include_directories(pairdepth PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(pairdepth PRIVATE PAIRDEPTH_VERSION="${PROJECT_VERSION}")
target_link_libraries(pairdepth PRIVATE pairdepth_dataset pairdepth_align pairdepth_sim pairdepth_io pairdepth_util pairdepth_warnings)
# pairdepth filter
target_sources(pairdepth PRIVATE command_filter.cc)
target_link_libraries(pairdepth PRIVATE pairdepth_filters pairdepth_warp)
# pairdepth denoise
target_sources(pairdepth PRIVATE command_denoise.cc)
target_link_libraries(pairdepth PRIVATE pairdepth_infer)
# pairdepth eval, pairdepth demo
target_sources(pairdepth PRIVATE command_eval.cc command_demo.cc)
target_link_libraries(pairdepth PRIVATE pairdepth_pipeline pairdepth_eval pairdepth_infer)

# End-to-end tests of the command line (exe/cli_test.sh beside this file drives the built binary).
if(PAIRDEPTH_BUILD_TESTS)
  add_test(NAME exe/cli_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:pairdepth>
                   ${PROJECT_SOURCE_DIR})
  set_tests_properties(exe/cli_test PROPERTIES LABELS "exe")
  # pairdepth demo --preset tiny, end to end (about 3.5 minutes on 2 cores, then the temporal and resume checks).
  # Its report is then opened in headless Chromium; the first screen is kept as
  # build/test-artifacts/report_first_screen.png.
  add_test(NAME exe/demo_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/demo_test.sh $<TARGET_FILE:pairdepth>
                   ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/test-artifacts)
  set_tests_properties(exe/demo_test PROPERTIES LABELS "exe;slow" TIMEOUT 900)
endif()
# pairdepth train (LibTorch)
target_sources(pairdepth PRIVATE command_train.cc)
target_link_libraries(pairdepth PRIVATE pairdepth_train)
# pairdepth mesh-distance (Open3D stays inside pairdepth_recon)
target_sources(pairdepth PRIVATE command_mesh_distance.cc)
# pairdepth fuse (TSDF fusion: recon/, the one library with Open3D)
target_sources(pairdepth PRIVATE command_fuse.cc)
target_link_libraries(pairdepth PRIVATE pairdepth_recon)
# pairdepth export (ONNX)
target_sources(pairdepth PRIVATE command_export.cc)
target_link_libraries(pairdepth PRIVATE pairdepth_deploy)
# pairdepth dataset merge
target_sources(pairdepth PRIVATE command_dataset.cc)
