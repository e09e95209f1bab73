# The learners (agents/*.cpp), their networks (networks/*.cpp), the native training kernels
# (fast/) and the guide controllers (guides/); each registers itself. The one layer on
# LibTorch, behind a precompiled header; the guides need none.
file(GLOB VALVERL_GUIDE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/guides/*.cpp)
file(GLOB VALVERL_AGENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/networks/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/fast/*.cpp)
# The training kernels call sgemm_ of the system's libblas.so.3 (OpenBLAS after setup.sh).
find_library(VALVERL_BLAS_LIBRARY NAMES blas REQUIRED)
valverl_layer(agents HEADERS agents SOURCES ${VALVERL_AGENT_SOURCES} ${VALVERL_GUIDE_SOURCES}
  LAYERS core firmware_logic LIBRARIES ${TORCH_LIBRARIES} ${VALVERL_BLAS_LIBRARY} ${CMAKE_DL_LIBS})
target_precompile_headers(valverl_agents PRIVATE <torch/torch.h>)
set_source_files_properties(${VALVERL_GUIDE_SOURCES} PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
# The kernels' element-wise loops (Polyak, copies) need the vectoriser; no contraction, which
# GCC does by default where FMA is baseline (AArch64) and would round otherwise than x86.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/fast/mlp_kernel.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/td3_fast.cpp ${CMAKE_CURRENT_SOURCE_DIR}/sac_fast.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/crossq_fast.cpp ${CMAKE_CURRENT_SOURCE_DIR}/fast/batch_renorm_kernel.cpp
  PROPERTIES COMPILE_OPTIONS "-O3;-ffp-contract=off")
# The native kernels: no fusing of multiply and add behind our back (every ISA must round
# alike, agents/fast/simd.h); no torch, so no precompiled header (its flags would differ).
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/fast/simd.cpp PROPERTIES
  COMPILE_OPTIONS "-O3;-ffp-contract=off" SKIP_PRECOMPILE_HEADERS ON)
