# Studies of trained runs: the sweep engine, its statistics, each run against its guide, the
# report's tables and figures.
file(GLOB VALVERL_STUDY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
valverl_layer(study HEADERS study SOURCES ${VALVERL_STUDY_SOURCES} LAYERS envs agents)
