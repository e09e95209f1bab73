# The layers of valverl as build targets (docs/architecture.md), each linking only these:
#
#   layer            links                          holds
#   core             (yaml-cpp, Eigen, HDF5, fmt)   config, registries, interfaces, trainer
#   firmware_logic   -                              the board's logic and protocol (headers)
#   envs             core                           plants, envs, schedules
#   agents           core, LibTorch                 learners, networks, kernels, guides
#   hardware         envs, firmware_logic           the bench on the host side
#   study            envs, agents                   sweeps, statistics, the report
#   export           envs, agents, firmware_logic   a trained actor to the board's model
#   cli              all of the above               the commands (experiments/src)
#
# valverl_layer(NAME HEADERS <dir>... [SOURCES <file>...] [LAYERS <layer>...]
#               [LIBRARIES <target>...])
# makes the object library valverl_<NAME> from SOURCES (an interface library without them).
# Its headers are the folders HEADERS, reachable as "<dir>/x.h" through the target only: the
# folder is linked under build/layers/<NAME>/, the target's one include directory. It links
# the LAYERS below it (their headers and libraries come with them) and external LIBRARIES, so
# an include of a layer it does not link fails to compile. tools/check_layers.py holds the
# allowed order and checks these calls and the includes against it.
#
# Object libraries, not static archives: every registration (agents, guides, networks, envs,
# schedules, commands) is a static initializer in a translation unit nothing else references,
# which a linker drops from an archive. valverl_all links every layer's objects into one
# archive, whole (experiments/CMakeLists.txt).
function(valverl_layer name)
  cmake_parse_arguments(L "" "" "HEADERS;SOURCES;LAYERS;LIBRARIES" ${ARGN})
  set(target valverl_${name})
  set(root ${CMAKE_BINARY_DIR}/layers/${name})
  file(MAKE_DIRECTORY ${root})
  foreach(dir ${L_HEADERS})
    if(NOT EXISTS ${root}/${dir})
      file(CREATE_LINK ${CMAKE_SOURCE_DIR}/${dir} ${root}/${dir} SYMBOLIC)
    endif()
  endforeach()
  if(L_SOURCES)
    add_library(${target} OBJECT ${L_SOURCES})
    set(scope PUBLIC)
  else()
    add_library(${target} INTERFACE)
    set(scope INTERFACE)
  endif()
  target_include_directories(${target} ${scope} ${root})
  foreach(layer ${L_LAYERS})
    target_link_libraries(${target} ${scope} valverl_${layer})
  endforeach()
  target_link_libraries(${target} ${scope} ${L_LIBRARIES})
  if(L_SOURCES)
    set_property(GLOBAL APPEND PROPERTY VALVERL_OBJECT_LAYERS ${target})
  endif()
endfunction()
