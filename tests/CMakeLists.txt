find_package(GTest REQUIRED)
include(GoogleTest)

# The tests' shared helpers ("tests/common/...") and what the build tells them
# (generated/hardware/bench_build.h); the layers' headers come with valverl_all.
valverl_layer(tests HEADERS tests)
target_include_directories(valverl_tests INTERFACE ${CMAKE_BINARY_DIR}/generated)

# The tests' scratch files go to a folder of this build's own (TMPDIR, which
# std::filesystem::temp_directory_path and Python's tempfile honour), so that two builds'
# suites running at once do not write the same fixed names; short, in /tmp, because MPI puts
# its sockets under TMPDIR and a socket's path is limited to 108 bytes.
string(MD5 valverl_build_hash "${CMAKE_BINARY_DIR}")
string(SUBSTRING "${valverl_build_hash}" 0 12 valverl_build_hash)
set(VALVERL_TEST_TMP "/tmp/valverl-tests-${valverl_build_hash}")
add_custom_target(valverl_test_tmp ALL COMMAND ${CMAKE_COMMAND} -E make_directory ${VALVERL_TEST_TMP})

# One binary per area; learning-quality tests are their own binary under the label
# "learning" so they can be run apart (ctest -L learning / -LE learning).
function(valverl_test_area area)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*.cpp)
  if(NOT sources)
    return()
  endif()
  set(target tests_${area})
  add_executable(${target} ${sources})
  target_link_libraries(${target} PRIVATE valverl_all valverl_tests GTest::gtest GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE VALVERL_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    VALVERL_BINARY_DIR="${CMAKE_BINARY_DIR}")
  gtest_discover_tests(${target} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS "${area}" ENVIRONMENT "TMPDIR=${VALVERL_TEST_TMP}" ${ARGN})
  add_dependencies(${target} valverl_test_tmp)
endfunction()

valverl_test_area(core)
valverl_test_area(envs)
valverl_test_area(agents)
# The bench without an emulator (protocol, firmware logic, the policy's fixed point, failing
# board doubles), and the firmware in the loop (the real firmware in simavr, in virtual time:
# its tests run beside any others, docs/bench.md "Virtual time").
valverl_test_area(hardware)
valverl_test_area(fil)
valverl_test_area(study)
valverl_test_area(export)
valverl_test_area(experiments)
valverl_test_area(learning RUN_SERIAL TRUE)
