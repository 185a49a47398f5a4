// Adam over one flat buffer. Every parameter's data and gradient are views into two contiguous float
// tensors, so zeroing, the gradient norm, clipping, the all-reduce and the Adam step are one pass each
// instead of a handful of LibTorch operators per parameter tensor (about 60 of them for an actor-critic),
// and the step is one fused loop (LibTorch's Adam makes five passes over every tensor).
// The numbers are torch::optim::Adam's (no weight decay, no amsgrad) up to float rounding.
#pragma once

#include <torch/torch.h>

#include <vector>

namespace mimicpool {

class FlatAdam {
 public:
  // `extra` floats follow the gradients in grads(): the caller's values that ride in the same all-reduce.
  FlatAdam(std::vector<torch::Tensor> params, double lr, int64_t extra = 0, double beta1 = 0.9, double beta2 = 0.999,
           double eps = 1e-8);

  // Zeroes the gradients (and the extra floats).
  void ZeroGrad();
  // The gradients of every parameter in order, then the `extra` floats: one contiguous 1-d tensor.
  torch::Tensor& grads() { return grads_; }
  // The L2 norm of all gradients together; scales them to max_norm if it is larger (as
  // torch::nn::utils::clip_grad_norm_, with the same 1e-6). Returns the norm before scaling.
  double ClipGradNorm(double max_norm);
  void Step();
  double learning_rate() const { return lr_; }
  void set_learning_rate(double lr) { lr_ = lr; }
  int64_t steps() const { return step_; }
  int64_t numel() const { return numel_; }

  void Save(torch::serialize::OutputArchive& ar) const;
  // Reads what Save wrote, or an archive of torch::optim::Adam over the same parameters (checkpoints written
  // before this class).
  void Load(torch::serialize::InputArchive& ar);

  // Makes every parameter and gradient a view of the buffers again, taking in its current value. Loading a
  // module (torch::load, Module::load) replaces a parameter's storage; every entry point calls this, so a
  // parameter that was re-pointed is never silently left out of the updates.
  void Bind();

 private:
  std::vector<torch::Tensor> params_;
  std::vector<int64_t> offsets_;
  int64_t numel_ = 0;
  torch::Tensor flat_, grads_, exp_avg_, exp_avg_sq_;
  double lr_, beta1_, beta2_, eps_;
  int64_t step_ = 0;
};

}  // namespace mimicpool
