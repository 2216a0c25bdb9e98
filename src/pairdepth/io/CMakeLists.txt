pairdepth_add_library(NAME io
  SRCS image_io.cc recording.cc recording_writer.cc readers.cc recording_stats.cc visualize.cc html.cc
       video.cc k4a_calibration.cc k4a_reader.cc rosbag_reader.cc stray_reader.cc
  DEPS pairdepth_geometry pairdepth_util opencv_core opencv_imgproc opencv_imgcodecs)
# FFmpeg and ROS stay private to io/: no header of io/ includes theirs.
target_link_libraries(pairdepth_io PRIVATE PkgConfig::FFMPEG pairdepth::rosbag)
# rosbag's headers pull in pluginlib, whose std::regex makes GCC 12 report a false
# -Wmaybe-uninitialized inside libstdc++ (<bits/std_function.h>) under -fsanitize=address
# at -O2; SYSTEM includes do not silence warnings from instantiated templates.
set_source_files_properties(rosbag_reader.cc rosbag_reader_test.cc PROPERTIES
                            COMPILE_OPTIONS "-Wno-maybe-uninitialized")

pairdepth_add_test(FOLDER io NAME html_test SRCS html_test.cc DEPS pairdepth_io)
pairdepth_add_test(FOLDER io NAME image_io_test SRCS image_io_test.cc DEPS pairdepth_io LABELS reader)
pairdepth_add_test(FOLDER io NAME recording_test SRCS recording_test.cc DEPS pairdepth_io LABELS reader)
pairdepth_add_test(FOLDER io NAME readers_test SRCS readers_test.cc DEPS pairdepth_io LABELS reader)
pairdepth_add_test(FOLDER io NAME recording_stats_test SRCS recording_stats_test.cc DEPS pairdepth_io)
pairdepth_add_test(FOLDER io NAME visualize_test SRCS visualize_test.cc DEPS pairdepth_io)
# The container readers' tests write their own files with the same libraries (libavformat's
# Matroska muxer, rosbag's writer), so they link them too.
pairdepth_add_test(FOLDER io NAME k4a_reader_test SRCS k4a_reader_test.cc
                   DEPS pairdepth_io PkgConfig::FFMPEG opencv_calib3d LABELS reader)
pairdepth_add_test(FOLDER io NAME rosbag_reader_test SRCS rosbag_reader_test.cc
                   DEPS pairdepth_io pairdepth::rosbag LABELS reader)
pairdepth_add_test(FOLDER io NAME stray_reader_test SRCS stray_reader_test.cc
                   DEPS pairdepth_io PkgConfig::FFMPEG LABELS reader)
