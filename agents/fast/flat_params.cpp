#include "agents/fast/flat_params.h"

namespace valverl {

FlatParams::FlatParams(torch::nn::Module& module) {
  int64_t total = 0;
  for (const auto& p : module.parameters()) total += p.numel();
  flat_ = torch::zeros({total}, torch::kFloat32);
  rebind(module);
}

void FlatParams::rebind(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  int64_t offset = 0;
  for (auto& p : module.parameters()) {
    const int64_t n = p.numel();
    auto view = flat_.narrow(0, offset, n).view(p.sizes());
    view.copy_(p);
    p.set_data(view);
    offset += n;
  }
}

}  // namespace valverl
