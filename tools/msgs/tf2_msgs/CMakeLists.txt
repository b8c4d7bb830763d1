# tf2_msgs with TFMessage only: the same definition as ROS 2 Jazzy's, so the same type hash (RIHS01_e369d0f0...).
cmake_minimum_required(VERSION 3.21)  # 3.21: the IMPORTED_TARGETS directory property used below
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

# The PyPI wheels export their <pkg>__rosidl_generator_py targets with the include directories of the machine
# that built them (/opt/python/cp311-cp311/...), which CMake refuses. Point them at this interpreter's Python
# and NumPy headers (the venv's python3 is first on PATH, see tools/build_msgs.sh).
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
get_property(imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(target IN LISTS imported)
  if(target MATCHES "__rosidl_generator_py$")
    set_target_properties(${target} PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME} "msg/TFMessage.msg" DEPENDENCIES geometry_msgs)
ament_export_dependencies(rosidl_default_runtime)
ament_package()
