configure_file(version.h.in ${CMAKE_BINARY_DIR}/generated/core/version.h @ONLY)

file(GLOB VALVERL_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(valverl_core OBJECT ${VALVERL_CORE_SOURCES})
target_link_libraries(valverl_core PUBLIC yaml-cpp Eigen3::Eigen nlohmann_json::nlohmann_json
  fmt::fmt hdf5::hdf5_cpp hdf5::hdf5 Threads::Threads)
target_include_directories(valverl_core PUBLIC ${HDF5_INCLUDE_DIRS})
