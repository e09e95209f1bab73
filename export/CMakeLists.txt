# A trained actor to the board's fixed-point model (firmware/logic/policy.h).
file(GLOB VALVERL_EXPORT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
valverl_layer(export HEADERS export SOURCES ${VALVERL_EXPORT_SOURCES}
  LAYERS envs agents firmware_logic)
