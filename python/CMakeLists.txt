# The Python module valverl: the package in python/valverl/ plus the extension valverl._core,
# assembled in build/python/valverl/ (PYTHONPATH=build/python). The extension links the
# library the valverl binary links, whole, so every registered env, guide and agent is there.
option(VALVERL_BUILD_PYTHON "Build the Python module (needs pybind11-dev, python3-dev)" ON)
if(NOT VALVERL_BUILD_PYTHON)
  return()
endif()
# Debian's interpreter (its numpy, torch, pandas); the first python3 on PATH may lack them.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.6 CONFIG REQUIRED)

set(VALVERL_PY_DIR ${CMAKE_BINARY_DIR}/python/valverl)
pybind11_add_module(valverl_python MODULE valverl_module.cpp)
set_target_properties(valverl_python PROPERTIES OUTPUT_NAME _core
  LIBRARY_OUTPUT_DIRECTORY ${VALVERL_PY_DIR})
target_link_libraries(valverl_python PRIVATE valverl_all)

# The pure-Python part, copied next to the extension on every build.
file(GLOB VALVERL_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/valverl/*.py)
set(VALVERL_PY_COPIES)
foreach(src ${VALVERL_PY_SOURCES})
  get_filename_component(fname ${src} NAME)
  add_custom_command(OUTPUT ${VALVERL_PY_DIR}/${fname}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${VALVERL_PY_DIR}/${fname}
    DEPENDS ${src})
  list(APPEND VALVERL_PY_COPIES ${VALVERL_PY_DIR}/${fname})
endforeach()
add_custom_target(valverl_python_sources ALL DEPENDS ${VALVERL_PY_COPIES})
add_dependencies(valverl_python valverl_python_sources)

# `pip install .` (pyproject.toml, setup.py) installs the package from this build.
install(TARGETS valverl_python LIBRARY DESTINATION valverl COMPONENT python EXCLUDE_FROM_ALL)

if(VALVERL_BUILD_TESTS)
  set(VALVERL_PY_TESTS ${CMAKE_SOURCE_DIR}/tests/python)
  set(VALVERL_PY_ENV "PYTHONPATH=${CMAKE_BINARY_DIR}/python"
    "VALVERL_BIN=$<TARGET_FILE:valverl>" "VALVERL_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
    "OMP_NUM_THREADS=1")
  # One ctest entry per test file: python -m unittest, Debian's interpreter.
  foreach(name env vec_env bad_input check_env guide_policy package sweep_curves)
    add_test(NAME python.${name}
      COMMAND ${Python_EXECUTABLE} -m unittest -v test_${name}
      WORKING_DIRECTORY ${VALVERL_PY_TESTS})
    set_tests_properties(python.${name} PROPERTIES LABELS python
      ENVIRONMENT "${VALVERL_PY_ENV}")
  endforeach()
  # pip runs a no-op build of the module: alone, so no other test loads it meanwhile.
  add_test(NAME python.pip_install COMMAND ${Python_EXECUTABLE} -m unittest -v test_pip_install
    WORKING_DIRECTORY ${VALVERL_PY_TESTS})
  set_tests_properties(python.pip_install PROPERTIES LABELS python RUN_SERIAL ON
    ENVIRONMENT "${VALVERL_PY_ENV}")
  # A learning run (3 seeds of at most 80 episodes): its own label too.
  add_test(NAME python.td3_example COMMAND ${Python_EXECUTABLE} -m unittest -v test_td3_example
    WORKING_DIRECTORY ${VALVERL_PY_TESTS})
  set_tests_properties(python.td3_example PROPERTIES LABELS "python;learning"
    ENVIRONMENT "${VALVERL_PY_ENV}" TIMEOUT 900)
endif()
