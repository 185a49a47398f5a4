// FlatAdam against LibTorch's Adam and clip_grad_norm_, and the buffer's bindings surviving what modules do.
#include "trainer/torch/flat_adam.h"

#include <gtest/gtest.h>

#include <functional>
#include <sstream>

#include "envs/common/error.h"

namespace mimicpool {
namespace {

// A small net with layer norms (weights, biases and norm parameters of several shapes).
torch::nn::Sequential Net() {
  return torch::nn::Sequential(torch::nn::Linear(7, 16), torch::nn::LayerNorm(torch::nn::LayerNormOptions({16})),
                               torch::nn::SiLU(), torch::nn::Linear(16, 3));
}

torch::Tensor Loss(torch::nn::Sequential& net, int step) {
  torch::manual_seed(100 + step);
  const torch::Tensor x = torch::randn({32, 7});
  return (net->forward(x) - torch::randn({32, 3})).pow(2).mean() * 50.0;  // large enough that clipping acts
}

// One unclipped step of each optimiser on Loss(net, step).
void StepOn(FlatAdam& opt, torch::nn::Sequential& net, int step) {
  opt.ZeroGrad();
  Loss(net, step).backward();
  opt.Step();
}
void StepOn(torch::optim::Adam& opt, torch::nn::Sequential& net, int step) {
  opt.zero_grad();
  Loss(net, step).backward();
  opt.step();
}

void CopyWeights(torch::nn::Sequential& from, torch::nn::Sequential& to) {
  torch::NoGradGuard ng;
  auto a = from->parameters(), b = to->parameters();
  for (size_t i = 0; i < a.size(); ++i) b[i].copy_(a[i]);
}

double MaxDifference(torch::nn::Sequential& a, torch::nn::Sequential& b) {
  double worst = 0;
  auto pa = a->parameters(), pb = b->parameters();
  for (size_t i = 0; i < pa.size(); ++i) worst = std::max(worst, (pa[i] - pb[i]).abs().max().item<double>());
  return worst;
}

// Writes with `save` and reads the bytes back with `load`, as a checkpoint does.
void ThroughBytes(const std::function<void(torch::serialize::OutputArchive&)>& save,
                  const std::function<void(torch::serialize::InputArchive&)>& load) {
  torch::serialize::OutputArchive out;
  save(out);
  std::stringstream bytes;
  out.save_to(bytes);
  torch::serialize::InputArchive in;
  in.load_from(bytes);
  load(in);
}

TEST(FlatAdam, StepsAsLibTorchsAdamWithClipping) {
  torch::manual_seed(1);
  auto ref = Net(), net = Net();
  CopyWeights(ref, net);
  torch::optim::Adam adam(ref->parameters(), torch::optim::AdamOptions(3e-3));
  FlatAdam flat(net->parameters(), 3e-3);
  int clipped = 0;
  for (int step = 0; step < 12; ++step) {
    if (step == 6) {  // a new rate mid-run, as the KL rule sets it
      for (auto& g : adam.param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(1e-3);
      flat.set_learning_rate(1e-3);
    }
    adam.zero_grad();
    Loss(ref, step).backward();
    const double ref_norm = torch::nn::utils::clip_grad_norm_(ref->parameters(), 1.0);
    adam.step();
    flat.ZeroGrad();
    Loss(net, step).backward();
    const double norm = flat.ClipGradNorm(1.0);
    EXPECT_NEAR(norm, ref_norm, 1e-4 * ref_norm) << "step " << step;
    clipped += ref_norm > 1.0;
    flat.Step();
    EXPECT_LT(MaxDifference(ref, net), 1e-5) << "step " << step;
  }
  EXPECT_GT(clipped, 0) << "the test should exercise the clipping";
  EXPECT_EQ(flat.steps(), 12);
}

TEST(FlatAdam, GradientsAccumulateInTheBufferAndTheExtraFloatsFollowThem) {
  torch::manual_seed(2);
  auto net = Net();
  FlatAdam flat(net->parameters(), 1e-3, /*extra=*/3);
  int64_t total = 0;
  for (const auto& p : net->parameters()) total += p.numel();
  EXPECT_EQ(flat.numel(), total);
  EXPECT_EQ(flat.grads().numel(), total + 3);
  flat.ZeroGrad();
  Loss(net, 0).backward();
  Loss(net, 1).backward();  // a second backward adds to the first
  std::vector<torch::Tensor> parts;
  for (const auto& p : net->parameters()) parts.push_back(p.grad().reshape({-1}));
  const torch::Tensor g = flat.grads();
  EXPECT_TRUE(torch::equal(g.narrow(0, 0, total), torch::cat(parts)));
  EXPECT_GT(g.narrow(0, 0, total).abs().sum().item<double>(), 0);
  EXPECT_EQ(g.narrow(0, total, 3).abs().sum().item<double>(), 0);
  flat.ZeroGrad();
  for (const auto& p : net->parameters()) EXPECT_EQ(p.grad().abs().sum().item<double>(), 0);
}

TEST(FlatAdam, AParameterWhoseStorageWasReplacedIsTakenInAndStillUpdated) {
  // Module::load and torch::load replace a parameter's storage (Tensor::set_): the optimiser must take in the
  // loaded value and keep updating the parameter, never a stale copy.
  torch::manual_seed(3);
  auto net = Net(), other = Net();
  FlatAdam flat(net->parameters(), 1e-2);
  ThroughBytes([&](auto& out) { other->save(out); }, [&](auto& in) { net->load(in); });
  EXPECT_EQ(MaxDifference(net, other), 0);
  flat.ZeroGrad();
  Loss(net, 0).backward();
  const torch::Tensor before = net->parameters()[0].detach().clone();
  flat.Step();
  EXPECT_GT((net->parameters()[0].detach() - before).abs().max().item<double>(), 0) << "the update reached the net";
  EXPECT_LT((net->parameters()[0].detach() - before).abs().max().item<double>(), 0.05) << "from the loaded value";
}

TEST(FlatAdam, SavedStateContinuesExactlyAndLibTorchAdamStateIsTakenIn) {
  torch::manual_seed(4);
  auto a = Net(), b = Net(), c = Net();
  CopyWeights(a, b);
  CopyWeights(a, c);
  FlatAdam fa(a->parameters(), 2e-3);
  torch::optim::Adam legacy(c->parameters(), torch::optim::AdamOptions(2e-3));
  for (int step = 0; step < 4; ++step) {
    StepOn(fa, a, step);
    StepOn(legacy, c, step);
  }
  // Our own format: b takes a's weights and state and then steps as a does, bit for bit.
  CopyWeights(a, b);
  FlatAdam fb(b->parameters(), 2e-3);
  ThroughBytes([&](auto& out) { fa.Save(out); }, [&](auto& in) { fb.Load(in); });
  EXPECT_EQ(fb.steps(), 4);
  // LibTorch's format (checkpoints written before FlatAdam): d takes c's weights and Adam state.
  auto d = Net();
  CopyWeights(c, d);
  FlatAdam fd(d->parameters(), 2e-3);
  ThroughBytes([&](auto& out) { legacy.save(out); }, [&](auto& in) { fd.Load(in); });
  EXPECT_EQ(fd.steps(), 4);
  for (int step = 4; step < 7; ++step) {
    StepOn(fa, a, step);
    StepOn(fb, b, step);
    StepOn(legacy, c, step);
    StepOn(fd, d, step);
  }
  EXPECT_EQ(MaxDifference(a, b), 0) << "a resumed optimiser continues exactly";
  EXPECT_LT(MaxDifference(c, d), 1e-5) << "LibTorch's Adam state was taken in";
  // A state of other networks is refused with the sizes.
  auto small = torch::nn::Sequential(torch::nn::Linear(2, 2));
  FlatAdam fs(small->parameters(), 1e-3);
  try {
    ThroughBytes([&](auto& out) { fa.Save(out); }, [&](auto& in) { fs.Load(in); });
    FAIL() << "a state of other networks was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("holds"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace mimicpool
