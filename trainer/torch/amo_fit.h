// AMO's module in LibTorch (`mimicpool amo fit`): the network, its normalisation, the TorchScript export
// (module.pt) and the folded float64 weights of module.h5 (envs/tasks/amo/amo_module.h evaluates them).
#pragma once

#include <torch/script.h>
#include <torch/torch.h>

#include <string>
#include <vector>

#include "envs/tasks/amo/amo_module.h"
#include "motion_data/amo/amo_dataset.h"

namespace mimicpool {

constexpr double kAmoLeakySlope = 0.01;  // torch.nn.LeakyReLU's default
constexpr double kAmoBatchNormEps = 1e-5;
// A column whose training std is below this (constant, e.g. an arm joint that never moved) is only centred:
// its std is taken as 1, so a value the module never saw shifts the network's input by the raw difference
// instead of by a millionfold one.
constexpr double kAmoConstantStd = 1e-6;

// The paper's MLP: Linear(12,512) BN LeakyReLU, Linear(512,512) BN LeakyReLU, Linear(512,256) BN LeakyReLU,
// Linear(256,15). On z-scored inputs, predicting z-scored outputs.
class AmoNetImpl : public torch::nn::Module {
 public:
  AmoNetImpl();
  torch::Tensor forward(torch::Tensor x);
  const std::vector<torch::nn::Linear>& linears() const { return linears_; }
  const std::vector<torch::nn::BatchNorm1d>& norms() const { return norms_; }

 private:
  std::vector<torch::nn::Linear> linears_;     // 4
  std::vector<torch::nn::BatchNorm1d> norms_;  // 3, after the first three linears
};
TORCH_MODULE(AmoNet);

// The network with the normalisation of its inputs and outputs (float32 tensors, [12] and [15]) and the
// training rows' input ranges.
struct AmoModel {
  AmoNet net;
  torch::Tensor in_mean, in_std, out_mean, out_std;
  std::vector<double> in_min, in_max;
  // Raw inputs [B, 12] -> joint angles [B, 15] (rad), batch norm in eval mode (switches the net to eval).
  torch::Tensor Predict(const torch::Tensor& x) const;
};

// module.pt: forward(x[B, 12]) -> [B, 15] rad, normalisation inside, batch norm with its running statistics.
// Built with torch::jit::Module::define from registered parameters and buffers, like BuildPolicyModule.
torch::jit::Module BuildAmoTorchScript(const AmoModel& model);

// module.h5's contents: each batch norm folded into the linear layer before it, in float64.
AmoModuleParams FoldAmoModel(const AmoModel& model, const std::string& robot,
                             const std::vector<std::string>& output_names, const std::string& training);

// The rows `amo fit` learns from (solved and not fallen in the hold check), split deterministically by
// `seed` into training and held-out rows (dataset row indices, each list ascending).
struct AmoSplit {
  std::vector<size_t> train, val;
  size_t total = 0, unsolved = 0, fell = 0;  // dataset rows, and those left out
};
AmoSplit SplitAmoRows(const AmoDataset& dataset, double val_share, uint64_t seed, const std::string& where);

}  // namespace mimicpool
