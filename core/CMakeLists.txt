configure_file(version.h.in ${CMAKE_BINARY_DIR}/generated/core/include/core/version.h @ONLY)
set(VALVERL_GIT_DESCRIBE_CPP ${CMAKE_BINARY_DIR}/generated/core/git_describe.cpp)
add_custom_target(valverl_git_describe
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${VALVERL_GIT_DESCRIBE_CPP}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/git_describe.cmake
  BYPRODUCTS ${VALVERL_GIT_DESCRIBE_CPP}
  COMMENT "git describe")

# The base layer: configuration, registries, the env and agent interfaces, the trainer, run
# logs, statistics, processes. No LibTorch.
file(GLOB VALVERL_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
valverl_layer(core HEADERS core
  SOURCES ${VALVERL_CORE_SOURCES} ${VALVERL_GIT_DESCRIBE_CPP}
  LIBRARIES yaml-cpp Eigen3::Eigen nlohmann_json::nlohmann_json fmt::fmt hdf5::hdf5_cpp
            hdf5::hdf5 Threads::Threads)
add_dependencies(valverl_core valverl_git_describe)
target_include_directories(valverl_core PUBLIC ${HDF5_INCLUDE_DIRS}
  ${CMAKE_BINARY_DIR}/generated/core/include)
