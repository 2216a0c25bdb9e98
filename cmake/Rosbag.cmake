# ROS 1 bag reading with Debian's packages librosbag-storage-dev and libsensor-msgs-dev.
# Debian's rosbag_storage.pc is unusable (it requires a pluginlib.pc that no package
# ships), so the headers and libraries are found here directly and wrapped in the imported
# target pairdepth::rosbag.
set(_ros_include_dirs)
foreach(header rosbag/bag.h pluginlib/class_loader.hpp class_loader/class_loader.hpp
               sensor_msgs/Image.h ros/time.h console_bridge/console.h)
  string(MAKE_C_IDENTIFIER "${header}" _var)
  find_path(ROS_INC_${_var} ${header}
            PATHS /usr/include /usr/include/pluginlib /usr/include/class_loader
                  /usr/include/rcpputils /usr/include/rcutils /usr/include/ament_index_cpp)
  if(NOT ROS_INC_${_var})
    message(FATAL_ERROR "ROS 1 headers not found (${header}): install librosbag-storage-dev and "
                        "libsensor-msgs-dev (scripts/setup does)")
  endif()
  list(APPEND _ros_include_dirs ${ROS_INC_${_var}})
endforeach()
foreach(extra /usr/include/pluginlib /usr/include/class_loader /usr/include/rcpputils
              /usr/include/rcutils /usr/include/ament_index_cpp)
  if(IS_DIRECTORY ${extra})
    list(APPEND _ros_include_dirs ${extra})
  endif()
endforeach()
list(REMOVE_DUPLICATES _ros_include_dirs)
set(_ros_libs)
foreach(lib rosbag_storage roscpp_serialization rostime console_bridge cpp_common
            boost_filesystem)
  find_library(ROS_LIB_${lib} ${lib})
  if(NOT ROS_LIB_${lib})
    message(FATAL_ERROR "ROS 1 library lib${lib} not found: install librosbag-storage-dev and "
                        "libsensor-msgs-dev (scripts/setup does)")
  endif()
  list(APPEND _ros_libs ${ROS_LIB_${lib}})
endforeach()
add_library(pairdepth_rosbag INTERFACE IMPORTED)
# SYSTEM: ROS's headers are not held to our -Werror.
set_target_properties(pairdepth_rosbag PROPERTIES
  INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${_ros_include_dirs}"
  INTERFACE_INCLUDE_DIRECTORIES "${_ros_include_dirs}"
  INTERFACE_LINK_LIBRARIES "${_ros_libs}")
add_library(pairdepth::rosbag ALIAS pairdepth_rosbag)
