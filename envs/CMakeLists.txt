# The valve parameter files are embedded in the binary: `--valve valve1` works anywhere.
file(GLOB VALVERL_VALVE_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/valves/*.yaml)
set(EMBED_OUT ${CMAKE_BINARY_DIR}/generated/envs/embedded_valves.cpp)
add_custom_command(OUTPUT ${EMBED_OUT}
  COMMAND ${CMAKE_COMMAND} -DOUT=${EMBED_OUT} -DDIR=${CMAKE_CURRENT_SOURCE_DIR}/valves
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_valves.cmake
  DEPENDS ${VALVERL_VALVE_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/embed_valves.cmake
  COMMENT "Embedding valve parameter files")

# Plants, envs and reference schedules. No LibTorch.
file(GLOB VALVERL_ENVS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/schedules/*.cpp)
# The valve fit's optimiser (envs/fitting.cpp): Debian's libnlopt-cxx-dev.
find_package(NLopt CONFIG REQUIRED)
valverl_layer(envs HEADERS envs SOURCES ${VALVERL_ENVS_SOURCES} ${EMBED_OUT} LAYERS core
  LIBRARIES NLopt::nlopt)
