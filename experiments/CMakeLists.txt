# All areas are object libraries gathered into one archive, linked whole, so that no
# self-registration (agents, guides, envs, commands) is dropped by the linker.
file(GLOB VALVERL_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER VALVERL_CLI_SOURCES EXCLUDE REGEX ".*/main\\.cpp$")
add_library(valverl_cli OBJECT ${VALVERL_CLI_SOURCES})
target_link_libraries(valverl_cli PUBLIC valverl_agents valverl_hardware cxxopts::cxxopts)
# Sweeps shard over MPI ranks when OpenMPI is there; the build works without it.
find_package(MPI COMPONENTS C)
if(MPI_C_FOUND)
  # OMPI_SKIP_MPICXX: the C API only (mpi.h would otherwise pull in the removed C++ bindings).
  target_compile_definitions(valverl_cli PRIVATE VALVERL_HAVE_MPI OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX)
  target_link_libraries(valverl_cli PUBLIC MPI::MPI_C)
endif()

add_library(valverl_lib STATIC)
# Linking an object library puts its objects into this archive (once: consumers of
# valverl_lib only inherit the usage requirements).
foreach(area core envs guides agents hardware cli)
  target_link_libraries(valverl_lib PUBLIC valverl_${area})
endforeach()

add_library(valverl_all INTERFACE)
target_link_libraries(valverl_all INTERFACE "$<LINK_LIBRARY:WHOLE_ARCHIVE,valverl_lib>")

add_executable(valverl src/main.cpp)
target_link_libraries(valverl PRIVATE valverl_all)
