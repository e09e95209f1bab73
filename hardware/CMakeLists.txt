# The bench on the host side: the serial link, the serial valve, the board's setup and the
# policy on board. No LibTorch.
file(GLOB VALVERL_HARDWARE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
valverl_layer(hardware HEADERS hardware SOURCES ${VALVERL_HARDWARE_SOURCES}
  LAYERS envs firmware_logic)
