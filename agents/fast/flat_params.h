// The LibTorch side of the fast path: a module's parameters as the kernels (mlp_kernel.h)
// read them.
#pragma once

#include <torch/torch.h>

#include <cstdint>

namespace valverl {

// All parameters of a module in one contiguous float32 buffer; the module's parameters are
// re-pointed to views of it, so Adam and Polyak run as one loop each.
class FlatParams {
 public:
  explicit FlatParams(torch::nn::Module& module);
  float* data() { return flat_.data_ptr<float>(); }
  const float* data() const { return flat_.data_ptr<float>(); }
  int64_t size() const { return flat_.numel(); }
  torch::Tensor& tensor() { return flat_; }
  // After something replaced the module's parameter storage (torch::load), copies the
  // values back into the flat buffer and re-points the parameters.
  void rebind(torch::nn::Module& module);

 private:
  torch::Tensor flat_;
};

}  // namespace valverl
