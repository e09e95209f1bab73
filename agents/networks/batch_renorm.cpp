// Batch renormalisation (Ioffe 2017, arXiv:1702.03275) and the MLP CrossQ's critics and actor
// are built of (Bhatt et al., ICLR 2024, section 3; SB3-contrib's BatchRenorm and
// create_mlp(pre_linear_modules=[BatchRenorm1d])):
//
//   h <- act(W BRN(h) + b) per hidden width, then out = W BRN(h) + b
//   BRN(h) = scale (h - mu) / sqrt(var + eps) + bias
//
// In training mode mu and var are the batch's (after `warmup_steps` training passes, the batch
// statistics corrected towards the running ones by r = clip(sigma_B / sigma, 1/r_max, r_max)
// and d = clip((mu_B - mu) / sigma, -d_max, d_max)), and the running statistics follow with
// rate `momentum`; in evaluation mode (torch::nn::Module::eval()) the running ones are used.
//
//   network: {type: batch_renorm_mlp, hidden: [256, 256], momentum: 0.01}
#include <fmt/format.h>

#include "agents/networks/network.h"

namespace valverl {
namespace {

struct BatchRenormMlpConfig {
  std::string type = "batch_renorm_mlp";
  std::vector<int> hidden = {256, 256};  // SB3-contrib's actor; its critic uses 1024 x 1024
  std::string activation = "relu";
  double momentum = 0.01;  // rate of the running statistics (SB3-contrib; JAX's 0.99 = 1 - it)
  double eps = 0.001;
  int64_t warmup_steps = 100000;  // training passes of plain batch normalisation first
  double r_max = 3.0;
  double d_max = 5.0;

  template <class V>
  void visit(V& v) {
    v("type", type, "network type (registered name)");
    v("hidden", hidden, "hidden layer widths", Range{1, 4096});
    v("activation", activation, "activation after each hidden layer", activation_names());
    v("momentum", momentum, "update rate of the running mean and variance", Range{0.0, 1.0});
    v("eps", eps, "added to the variance", Range{1e-12, 1.0});
    v("warmup_steps", warmup_steps,
      "training passes normalised by batch statistics alone before renormalisation",
      Range{0, 1e12});
    v("r_max", r_max, "bound of the scale correction r", Range{1.0, 1e6});
    v("d_max", d_max, "bound of the shift correction d", Range{0.0, 1e6});
  }
  void validate(const YamlReader& r) const {
    if (hidden.empty()) r.fail("hidden", "needs at least one hidden layer");
  }
};

class BatchRenormImpl : public torch::nn::Module {
 public:
  BatchRenormImpl(int features, const BatchRenormMlpConfig& c)
      : c_(c),
        scale_(register_parameter("scale", torch::ones({features}))),
        bias_(register_parameter("bias", torch::zeros({features}))),
        mean_(register_buffer("running_mean", torch::zeros({features}))),
        var_(register_buffer("running_var", torch::ones({features}))),
        steps_(register_buffer("steps", torch::zeros({1}, torch::kInt64))) {}

  torch::Tensor forward(const torch::Tensor& x) {
    torch::Tensor mean = mean_, var = var_;
    if (is_training()) {
      const auto batch_mean = x.mean(0), batch_var = x.var(0);
      mean = batch_mean;
      var = batch_var;
      if (steps_.item<int64_t>() > c_.warmup_steps) {
        const auto sigma = (var_ + c_.eps).sqrt();
        const auto r =
            ((batch_var + c_.eps).sqrt() / sigma).detach().clamp(1.0 / c_.r_max, c_.r_max);
        const auto d = ((batch_mean - mean_) / sigma).detach().clamp(-c_.d_max, c_.d_max);
        mean = batch_mean - d * batch_var.sqrt() / r;
        var = batch_var / (r * r);
      }
      torch::NoGradGuard no_grad;
      mean_ += c_.momentum * (batch_mean.detach() - mean_);
      var_ += c_.momentum * (batch_var.detach() - var_);
      steps_ += 1;
    }
    return scale_ * (x - mean) / (var + c_.eps).sqrt() + bias_;
  }

 private:
  BatchRenormMlpConfig c_;
  torch::Tensor scale_, bias_, mean_, var_, steps_;
};
TORCH_MODULE(BatchRenorm);

class BatchRenormMlp : public Network {
 public:
  BatchRenormMlp(const BatchRenormMlpConfig& c, int in, int out)
      : c_(c), act_(parse_activation(c.activation)) {
    int width = in;
    std::vector<int> sizes = c.hidden;
    sizes.push_back(out);
    for (std::size_t l = 0; l < sizes.size(); ++l) {
      brn_.push_back(register_module("brn" + std::to_string(l), BatchRenorm(width, c)));
      fc_.push_back(register_module("fc" + std::to_string(l), torch::nn::Linear(width, sizes[l])));
      width = sizes[l];
    }
  }
  torch::Tensor forward(torch::Tensor x) override {
    for (std::size_t l = 0; l < fc_.size(); ++l) {
      x = fc_[l]->forward(brn_[l]->forward(x));
      if (l + 1 < fc_.size()) x = activate(act_, x);
    }
    return x;
  }
  std::optional<BatchRenormShape> batch_renorm_relu() const override {
    if (act_ != Activation::kRelu) return std::nullopt;
    return BatchRenormShape{c_.hidden, {c_.momentum, c_.eps, c_.warmup_steps, c_.r_max, c_.d_max}};
  }
  std::string describe() const override {
    std::string h;
    for (int w : c_.hidden) h += (h.empty() ? "" : "x") + std::to_string(w);
    return fmt::format("batch_renorm_mlp({}, {})", h, c_.activation);
  }
  YAML::Node resolved_config() const override { return to_yaml(c_); }

 private:
  BatchRenormMlpConfig c_;
  Activation act_;
  std::vector<BatchRenorm> brn_;
  std::vector<torch::nn::Linear> fc_;
};

}  // namespace

VALVERL_REGISTER_CONFIG(NetworkRegistry, "batch_renorm_mlp", BatchRenormMlpConfig,
                        [](const NetworkContext& ctx) -> std::unique_ptr<Network> {
                          return std::make_unique<BatchRenormMlp>(
                              read_config<BatchRenormMlpConfig>(ctx.config, ctx.file, ctx.key),
                              ctx.in, ctx.out);
                        });

}  // namespace valverl
