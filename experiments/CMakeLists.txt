# The CLI: the command registry and the options every command shares (cli/), and the
# commands (experiments/src/cmd_*.cpp), each a parse, a library call and a print.
file(GLOB VALVERL_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/cli/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/cmd_*.cpp)
valverl_layer(cli HEADERS cli SOURCES ${VALVERL_CLI_SOURCES}
  LAYERS core envs agents hardware study export LIBRARIES cxxopts::cxxopts)
# The report and tune-hp run the scripts of the source tree.
target_compile_definitions(valverl_cli PRIVATE VALVERL_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# Sweeps shard over MPI ranks when OpenMPI is there; the build works without it.
find_package(MPI COMPONENTS C)
if(MPI_C_FOUND)
  # OMPI_SKIP_MPICXX: the C API only (mpi.h would otherwise pull in the removed C++ bindings).
  target_compile_definitions(valverl_cli PRIVATE VALVERL_HAVE_MPI OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX)
  target_link_libraries(valverl_cli PUBLIC MPI::MPI_C)
endif()

# Every layer's objects in one archive, linked whole, so that no self-registration is dropped
# (cmake/valverl_layer.cmake). Linking an object library puts its objects into this archive
# (once: consumers of valverl_lib only inherit the usage requirements).
add_library(valverl_lib STATIC)
get_property(VALVERL_OBJECT_LAYERS GLOBAL PROPERTY VALVERL_OBJECT_LAYERS)
target_link_libraries(valverl_lib PUBLIC ${VALVERL_OBJECT_LAYERS})

add_library(valverl_all INTERFACE)
target_link_libraries(valverl_all INTERFACE "$<LINK_LIBRARY:WHOLE_ARCHIVE,valverl_lib>")

add_executable(valverl src/main.cpp)
target_link_libraries(valverl PRIVATE valverl_all)
