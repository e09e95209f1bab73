configure_file(version.h.in ${CMAKE_BINARY_DIR}/generated/core/version.h @ONLY)
set(VALVERL_GIT_DESCRIBE_CPP ${CMAKE_BINARY_DIR}/generated/core/git_describe.cpp)
add_custom_target(valverl_git_describe
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${VALVERL_GIT_DESCRIBE_CPP}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/git_describe.cmake
  BYPRODUCTS ${VALVERL_GIT_DESCRIBE_CPP}
  COMMENT "git describe")

file(GLOB VALVERL_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(valverl_core OBJECT ${VALVERL_CORE_SOURCES} ${VALVERL_GIT_DESCRIBE_CPP})
add_dependencies(valverl_core valverl_git_describe)
target_link_libraries(valverl_core PUBLIC yaml-cpp Eigen3::Eigen nlohmann_json::nlohmann_json
  fmt::fmt hdf5::hdf5_cpp hdf5::hdf5 Threads::Threads)
target_include_directories(valverl_core PUBLIC ${HDF5_INCLUDE_DIRS})
