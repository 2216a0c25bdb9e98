pairdepth_add_library(NAME util
  SRCS check.cc digest.cc files.cc json.cc logging.cc memory.cc options.cc parallel.cc process.cc progress.cc stats.cc strings.cc subprocess.cc training_log.cc
  DEPS opencv_core nlohmann_json::nlohmann_json spdlog::spdlog CLI11::CLI11 glog::glog Threads::Threads)

if(PAIRDEPTH_BUILD_TESTS)
  add_library(pairdepth_testing STATIC testing.cc)
  target_include_directories(pairdepth_testing PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_compile_definitions(pairdepth_testing PRIVATE
                             PAIRDEPTH_SOURCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}")
  target_link_libraries(pairdepth_testing PUBLIC GTest::gtest pairdepth_util PRIVATE pairdepth_warnings)

  pairdepth_add_test(FOLDER util NAME strings_test SRCS strings_test.cc DEPS pairdepth_util)
  pairdepth_add_test(FOLDER util NAME files_test SRCS files_test.cc DEPS pairdepth_util)
  pairdepth_add_test(FOLDER util NAME digest_test SRCS digest_test.cc DEPS pairdepth_util)
  pairdepth_add_test(FOLDER util NAME json_test SRCS json_test.cc DEPS pairdepth_util)
  pairdepth_add_test(FOLDER util NAME options_test SRCS options_test.cc DEPS pairdepth_util)
  pairdepth_add_test(FOLDER util NAME progress_test SRCS progress_test.cc DEPS pairdepth_util)
  pairdepth_add_test(FOLDER util NAME parallel_test SRCS parallel_test.cc DEPS pairdepth_util)
  pairdepth_add_test(FOLDER util NAME memory_test SRCS memory_test.cc DEPS pairdepth_util)
  pairdepth_add_test(FOLDER util NAME process_test SRCS process_test.cc DEPS pairdepth_util)
  pairdepth_add_test(FOLDER util NAME subprocess_test SRCS subprocess_test.cc DEPS pairdepth_util)
  pairdepth_add_test(FOLDER util NAME stats_test SRCS stats_test.cc DEPS pairdepth_util)
  pairdepth_add_test(FOLDER util NAME training_log_test SRCS training_log_test.cc DEPS pairdepth_util)
endif()
