cmake_minimum_required(VERSION 3.25)
project(valverl VERSION 0.1.0 LANGUAGES C CXX)

# Deep RL for real, non-linear, stochastic actuators: the throttle valve of
# Daoudi et al., "Improving a PI controller with RL on a throttle valve benchmark".

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()
# -O2 everywhere: the simulator's inner loop and the tests' learning runs need it.
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG")

option(VALVERL_BUILD_TESTS "Build the GoogleTest suites" ON)
option(VALVERL_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(VALVERL_BUILD_FIRMWARE "Build the AVR firmware (needs gcc-avr, avr-libc)" ON)
option(VALVERL_BUILD_SIMAVR "Build the firmware-in-the-loop emulator (needs libsimavr-dev)" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(cxxopts REQUIRED)
# cxxopts splits a repeatable option's value at commas, so `--set agent.hidden=[64,64]` became
# two broken overrides and `--note` lost text after a comma. Ours repeat, never list: the
# delimiter is NUL, which no argument holds. On the imported target, so that every translation
# unit that includes cxxopts.hpp sees the same definition.
set_property(TARGET cxxopts::cxxopts APPEND PROPERTY INTERFACE_COMPILE_DEFINITIONS
  "CXXOPTS_VECTOR_DELIMITER=char(0)")
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(nlohmann_json 3 REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
# Torch last: its config script mutates CMAKE_CXX_FLAGS.
find_package(Torch REQUIRED)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# One library per layer, each linking only the layers below it (cmake/valverl_layer.cmake,
# docs/architecture.md): no include directory is global.
include(cmake/valverl_layer.cmake)
# The board's logic and protocol: plain C++ headers that build for the host and the AVR.
valverl_layer(firmware_logic HEADERS firmware)
add_subdirectory(core)
add_subdirectory(envs)
add_subdirectory(agents)
add_subdirectory(hardware)
add_subdirectory(study)
add_subdirectory(export)
add_subdirectory(firmware)
add_subdirectory(tools/fil)
add_subdirectory(experiments)
if(VALVERL_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(VALVERL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
