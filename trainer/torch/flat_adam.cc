#include "trainer/torch/flat_adam.h"

#include <ATen/Parallel.h>

#include <cmath>
#include <string>

#include "envs/common/error.h"

namespace mimicpool {

FlatAdam::FlatAdam(std::vector<torch::Tensor> params, double lr, int64_t extra, double beta1, double beta2, double eps)
    : params_(std::move(params)), lr_(lr), beta1_(beta1), beta2_(beta2), eps_(eps) {
  for (const torch::Tensor& p : params_) {
    if (p.scalar_type() != torch::kFloat) throw Error("FlatAdam: every parameter must be float32");
    offsets_.push_back(numel_);
    numel_ += p.numel();
  }
  flat_ = torch::zeros({numel_});
  grads_ = torch::zeros({numel_ + extra});
  exp_avg_ = torch::zeros({numel_});
  exp_avg_sq_ = torch::zeros({numel_});
  Bind();
}

void FlatAdam::Bind() {
  // Pointer checks first: making the views costs more than the whole check (it runs before every step).
  float* const data0 = flat_.data_ptr<float>();
  float* const grad0 = grads_.data_ptr<float>();
  torch::NoGradGuard ng;
  for (size_t i = 0; i < params_.size(); ++i) {
    torch::Tensor& p = params_[i];
    if (p.data_ptr() != data0 + offsets_[i]) {
      const torch::Tensor data = flat_.narrow(0, offsets_[i], p.numel()).view(p.sizes());
      data.copy_(p.detach());
      p.set_data(data);
    }
    const torch::Tensor& g = p.grad();
    if (!g.defined() || g.data_ptr() != grad0 + offsets_[i]) {
      const torch::Tensor grad = grads_.narrow(0, offsets_[i], p.numel()).view(p.sizes());
      // A gradient made outside the buffer is taken in; none at all is a zero gradient.
      if (g.defined())
        grad.copy_(g);
      else
        grad.zero_();
      p.mutable_grad() = grad;
    }
  }
}

void FlatAdam::ZeroGrad() {
  Bind();
  grads_.zero_();
}

double FlatAdam::ClipGradNorm(double max_norm) {
  Bind();
  torch::NoGradGuard ng;
  torch::Tensor g = grads_.narrow(0, 0, numel_);
  const double norm = g.norm().item<double>();
  const double coef = max_norm / (norm + 1e-6);
  if (coef < 1.0) g.mul_(coef);
  return norm;
}

void FlatAdam::Step() {
  Bind();
  ++step_;
  // In float, as LibTorch's Adam computes on float tensors.
  const float b1 = static_cast<float>(beta1_), b2 = static_cast<float>(beta2_), eps = static_cast<float>(eps_);
  const float step_size = static_cast<float>(lr_ / (1.0 - std::pow(beta1_, static_cast<double>(step_))));
  const float inv_sqrt_bc2 = static_cast<float>(1.0 / std::sqrt(1.0 - std::pow(beta2_, static_cast<double>(step_))));
  float* p = flat_.data_ptr<float>();
  const float* g = grads_.data_ptr<float>();
  float* m = exp_avg_.data_ptr<float>();
  float* v = exp_avg_sq_.data_ptr<float>();
  // Elementwise: the same numbers whatever the thread count.
  at::parallel_for(0, numel_, 1 << 15, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      m[i] = m[i] * b1 + g[i] * (1.0f - b1);
      v[i] = v[i] * b2 + g[i] * g[i] * (1.0f - b2);
      p[i] -= step_size * m[i] / (std::sqrt(v[i]) * inv_sqrt_bc2 + eps);
    }
  });
}

void FlatAdam::Save(torch::serialize::OutputArchive& ar) const {
  ar.write("flat_adam_step", torch::tensor(step_));
  ar.write("flat_adam_exp_avg", exp_avg_);
  ar.write("flat_adam_exp_avg_sq", exp_avg_sq_);
}

void FlatAdam::Load(torch::serialize::InputArchive& ar) {
  Bind();
  torch::NoGradGuard ng;
  torch::Tensor step;
  if (ar.try_read("flat_adam_step", step)) {
    torch::Tensor m, v;
    ar.read("flat_adam_exp_avg", m);
    ar.read("flat_adam_exp_avg_sq", v);
    if (m.numel() != numel_ || v.numel() != numel_)
      throw Error("optimizer state holds " + std::to_string(m.numel()) + " parameters, the networks have " +
                  std::to_string(numel_));
    exp_avg_.copy_(m.reshape({-1}));
    exp_avg_sq_.copy_(v.reshape({-1}));
    step_ = step.item<int64_t>();
    return;
  }
  // A checkpoint of LibTorch's Adam: load it into one over the same parameters, then take its state in.
  torch::optim::Adam legacy(params_, torch::optim::AdamOptions(lr_));
  legacy.load(ar);
  exp_avg_.zero_();
  exp_avg_sq_.zero_();
  step_ = 0;
  for (size_t i = 0; i < params_.size(); ++i) {
    const auto it = legacy.state().find(c10::guts::to_string(params_[i].unsafeGetTensorImpl()));
    if (it == legacy.state().end()) continue;
    const auto& s = static_cast<const torch::optim::AdamParamState&>(*it->second);
    exp_avg_.narrow(0, offsets_[i], params_[i].numel()).copy_(s.exp_avg().reshape({-1}));
    exp_avg_sq_.narrow(0, offsets_[i], params_[i].numel()).copy_(s.exp_avg_sq().reshape({-1}));
    step_ = std::max(step_, s.step());
  }
}

}  // namespace mimicpool
