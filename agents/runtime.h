// The numerical runtime of the learning agents: threads and BLAS.
#pragma once

#include <string>

namespace valverl {

// One intra-op thread for LibTorch and for OpenBLAS: on these tiny matrices more threads
// are slower; parallelism goes across runs.
void use_single_thread();
// Which BLAS the training kernels run on: the library that provides sgemm_ (and OpenBLAS's
// own configuration string when it is OpenBLAS).
std::string blas_in_use();

}  // namespace valverl
