// `mimicpool amo fit`: AMO's module trained on an AMO dataset (solved, held rows), exported as TorchScript
// (module.pt) and as folded float64 weights (module.h5), with a learning curve, a held-out report against
// the mean predictor and an out-of-distribution sweep of the four commands.
//
// Normalisation: inputs are z-scored with the training rows' mean and std (a constant column only centred,
// see kAmoConstantStd); the
// network predicts z-scored joint angles and the modules un-z-score them, so the loss weighs every joint by
// its own spread (the ankle's small range counts as much as the hip's) and the output layer starts at the
// right scale. Reported losses and errors are un-normalised (rad^2, rad).
#include "trainer/torch/amo_fit.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numeric>
#include <random>
#include <sstream>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/common/threads.h"
#include "trainer/trainer.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

constexpr int kAmoHidden[] = {512, 512, 256};
constexpr size_t kMinRows = 20;       // usable rows below which a fit means nothing
constexpr double kMinLrShare = 0.05;  // the cosine decay ends at this share of --lr
constexpr int kOodPoints = 41;
constexpr double kOodSpan = 1.5;  // the sweep is this many times as wide as the training range, same centre
constexpr int kCommands = 4;      // the first inputs: height, torso yaw, pitch, roll

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

// Rows `rows` of a row-major (n, cols) array as a float32 tensor [rows, cols].
torch::Tensor Gather(const std::vector<double>& data, int cols, const std::vector<size_t>& rows) {
  torch::Tensor t = torch::empty({static_cast<long>(rows.size()), cols}, torch::kFloat32);
  float* p = t.data_ptr<float>();
  for (size_t r = 0; r < rows.size(); ++r)
    for (int c = 0; c < cols; ++c) p[r * cols + c] = static_cast<float>(data[rows[r] * cols + c]);
  return t;
}

// Column std of rows [N, cols] (computed in float64), 1 where a column is constant (kAmoConstantStd).
torch::Tensor ColumnStd(const torch::Tensor& rows) {
  const torch::Tensor std = rows.to(torch::kFloat64).std(0, false);
  return torch::where(std < kAmoConstantStd, torch::ones_like(std), std).to(torch::kFloat32);
}

// Column minimum and maximum of rows `rows` of a row-major (n, cols) array, in float64 (the raw values: a
// training value is in range however it rounds to float32).
void ColumnRange(const std::vector<double>& data, int cols, const std::vector<size_t>& rows, std::vector<double>* lo,
                 std::vector<double>* hi) {
  lo->assign(cols, INFINITY);
  hi->assign(cols, -INFINITY);
  for (size_t r : rows)
    for (int c = 0; c < cols; ++c) {
      (*lo)[c] = std::min((*lo)[c], data[r * cols + c]);
      (*hi)[c] = std::max((*hi)[c], data[r * cols + c]);
    }
}

std::vector<double> ToDoubles(const torch::Tensor& t) {
  torch::Tensor c = t.detach().to(torch::kFloat64).contiguous().view(-1);
  return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
}

void CheckOptions(const AmoFitOptions& o) {
  if (o.epochs < 1) throw Error("amo fit --epochs: expected at least 1, got " + std::to_string(o.epochs));
  if (o.batch < 2)
    throw Error("amo fit --batch: expected at least 2 (batch norm needs two rows per minibatch), got " +
                std::to_string(o.batch));
  if (!(o.val_share > 0 && o.val_share < 1))
    throw Error("amo fit --val-share: expected a share between 0 and 1 (exclusive), got " + Fmt("%g", o.val_share));
  if (!(o.lr > 0) || !std::isfinite(o.lr))
    throw Error("amo fit --lr: expected a positive learning rate, got " + Fmt("%g", o.lr));
}

// Per-joint error statistics of predictions against targets, both [N, 15] in rad.
struct ErrorStats {
  std::vector<double> rmse, max_abs;
  double MeanRmse() const { return std::accumulate(rmse.begin(), rmse.end(), 0.0) / rmse.size(); }
  double MeanMax() const { return std::accumulate(max_abs.begin(), max_abs.end(), 0.0) / max_abs.size(); }
  double Mse() const {
    double sum = 0;
    for (double e : rmse) sum += e * e;
    return sum / rmse.size();
  }
};
ErrorStats Errors(const torch::Tensor& pred, const torch::Tensor& target) {
  torch::Tensor e = (pred.to(torch::kFloat64) - target.to(torch::kFloat64));
  return {ToDoubles(e.pow(2).mean(0).sqrt()), ToDoubles(std::get<0>(e.abs().max(0)))};
}

double CosineLr(double lr, int epoch, int epochs) {
  const double t = epochs > 1 ? static_cast<double>(epoch) / (epochs - 1) : 0.0;
  return lr * (kMinLrShare + (1 - kMinLrShare) * 0.5 * (1 + std::cos(M_PI * t)));
}

std::string OodCsv(const AmoModule& module, const std::vector<std::string>& joints) {
  const AmoModuleParams& p = module.params();
  std::ostringstream csv;
  csv << "command,value,in_range";
  for (const std::string& j : joints) csv << "," << j;
  csv << "\n";
  std::vector<double> in(kAmoInputs), out(kAmoOutputs);
  char buf[32];
  for (int c = 0; c < kCommands; ++c) {
    const double lo = p.input_min[c], hi = p.input_max[c];
    const double centre = 0.5 * (lo + hi), half = 0.5 * kOodSpan * (hi - lo);
    for (int k = 0; k < kOodPoints; ++k) {
      // The other inputs at their training means (kept in range: a constant column's float32 mean can round
      // past its float64 value).
      for (int i = 0; i < kAmoInputs; ++i) in[i] = std::clamp(p.input_mean[i], p.input_min[i], p.input_max[i]);
      in[c] = centre - half + 2 * half * k / (kOodPoints - 1);
      module.Evaluate(in.data(), out.data());
      std::snprintf(buf, sizeof buf, "%.6g", in[c]);
      csv << kAmoInputNames[c] << "," << buf << "," << (module.FirstOutOfRange(in.data()) < 0 ? 1 : 0);
      for (double v : out) {
        std::snprintf(buf, sizeof buf, "%.6g", v);
        csv << "," << buf;
      }
      csv << "\n";
    }
  }
  return csv.str();
}

}  // namespace

// --- The network -----------------------------------------------------------------------------------------

AmoNetImpl::AmoNetImpl() {
  int in = kAmoInputs;
  for (int i = 0; i < 3; ++i) {
    linears_.push_back(register_module("linear" + std::to_string(i), torch::nn::Linear(in, kAmoHidden[i])));
    norms_.push_back(
        register_module("norm" + std::to_string(i),
                        torch::nn::BatchNorm1d(torch::nn::BatchNorm1dOptions(kAmoHidden[i]).eps(kAmoBatchNormEps))));
    in = kAmoHidden[i];
  }
  linears_.push_back(register_module("linear3", torch::nn::Linear(in, kAmoOutputs)));
}

torch::Tensor AmoNetImpl::forward(torch::Tensor x) {
  for (size_t i = 0; i < norms_.size(); ++i) x = torch::leaky_relu(norms_[i](linears_[i](x)), kAmoLeakySlope);
  return linears_.back()(x);
}

torch::Tensor AmoModel::Predict(const torch::Tensor& x) const {
  torch::NoGradGuard ng;
  AmoNet n = net;
  n->eval();
  return n->forward((x.to(torch::kFloat32) - in_mean) / in_std) * out_std + out_mean;
}

torch::jit::Module BuildAmoTorchScript(const AmoModel& model) {
  torch::NoGradGuard ng;
  torch::jit::Module m("MimicpoolAmoModule");
  m.register_buffer("in_mean", model.in_mean.to(torch::kFloat32).clone());
  m.register_buffer("in_std", model.in_std.to(torch::kFloat32).clone());
  m.register_buffer("out_mean", model.out_mean.to(torch::kFloat32).clone());
  m.register_buffer("out_std", model.out_std.to(torch::kFloat32).clone());
  std::ostringstream src;
  src << "def forward(self, x):\n";
  src << "    x = (x.float() - self.in_mean) / self.in_std\n";
  const auto& lin = model.net->linears();
  const auto& bn = model.net->norms();
  for (size_t i = 0; i < lin.size(); ++i) {
    const std::string k = std::to_string(i);
    m.register_parameter("w" + k, lin[i]->weight.detach().clone(), false);
    m.register_parameter("b" + k, lin[i]->bias.detach().clone(), false);
    src << "    x = torch.linear(x, self.w" << k << ", self.b" << k << ")\n";
    if (i == bn.size()) break;
    m.register_parameter("bn_w" + k, bn[i]->weight.detach().clone(), false);
    m.register_parameter("bn_b" + k, bn[i]->bias.detach().clone(), false);
    m.register_buffer("bn_mean" + k, bn[i]->running_mean.detach().clone());
    m.register_buffer("bn_var" + k, bn[i]->running_var.detach().clone());
    src << "    x = torch.batch_norm(x, self.bn_w" << k << ", self.bn_b" << k << ", self.bn_mean" << k
        << ", self.bn_var" << k << ", False, 0.0, " << kAmoBatchNormEps << ", False)\n";
    src << "    x = torch.leaky_relu(x, " << kAmoLeakySlope << ")\n";
  }
  src << "    return x * self.out_std + self.out_mean\n";
  m.define(src.str());
  m.eval();
  return m;
}

AmoModuleParams FoldAmoModel(const AmoModel& model, const std::string& robot,
                             const std::vector<std::string>& output_names, const std::string& training) {
  torch::NoGradGuard ng;
  AmoModuleParams p;
  p.robot = robot;
  p.training = training;
  p.input_names.assign(kAmoInputNames.begin(), kAmoInputNames.end());
  p.output_names = output_names;
  p.input_mean = ToDoubles(model.in_mean);
  p.input_std = ToDoubles(model.in_std);
  p.output_mean = ToDoubles(model.out_mean);
  p.output_std = ToDoubles(model.out_std);
  p.input_min = model.in_min;
  p.input_max = model.in_max;
  p.leaky_relu_slope = kAmoLeakySlope;
  const auto& lin = model.net->linears();
  const auto& bn = model.net->norms();
  for (size_t i = 0; i < lin.size(); ++i) {
    torch::Tensor w = lin[i]->weight.detach().to(torch::kFloat64), b = lin[i]->bias.detach().to(torch::kFloat64);
    if (i < bn.size()) {
      // eval-mode BN(y) = (y - mean) * s + beta, s = gamma / sqrt(var + eps), applied to y = W x + b.
      const torch::Tensor s = bn[i]->weight.detach().to(torch::kFloat64) /
                              (bn[i]->running_var.detach().to(torch::kFloat64) + kAmoBatchNormEps).sqrt();
      w = w * s.unsqueeze(1);
      b = (b - bn[i]->running_mean.detach().to(torch::kFloat64)) * s + bn[i]->bias.detach().to(torch::kFloat64);
    }
    AmoModuleParams::Layer l;
    l.outputs = static_cast<int>(w.size(0));
    l.inputs = static_cast<int>(w.size(1));
    l.weight = ToDoubles(w);
    l.bias = ToDoubles(b);
    p.layers.push_back(std::move(l));
  }
  return p;
}

AmoSplit SplitAmoRows(const AmoDataset& ds, double val_share, uint64_t seed, const std::string& where) {
  AmoSplit s;
  s.total = ds.rows();
  std::vector<size_t> usable;
  for (size_t r = 0; r < ds.rows(); ++r) {
    if (ds.solved[r] != 1) {
      ++s.unsolved;
    } else if (ds.held[r] == 0) {
      ++s.fell;
    } else {
      for (int j = 0; j < kAmoOutputs; ++j)
        if (!std::isfinite(ds.lower[r * kAmoOutputs + j]))
          throw Error(where + ": lower: row " + std::to_string(r) + " is solved but not finite");
      usable.push_back(r);
    }
  }
  if (usable.size() < kMinRows)
    throw Error(where + ": " + std::to_string(usable.size()) +
                " usable rows (solved, not fallen in the hold check) of " + std::to_string(s.total) + " (" +
                std::to_string(s.unsolved) + " unsolved, " + std::to_string(s.fell) +
                " fell in the hold check); amo fit needs at least " + std::to_string(kMinRows));
  // Fisher-Yates on mt19937_64's raw output (specified bit for bit, unlike std's distributions): the same
  // seed gives the same split with any standard library.
  std::mt19937_64 rng(seed);
  for (size_t i = usable.size() - 1; i > 0; --i) std::swap(usable[i], usable[rng() % (i + 1)]);
  const long n = static_cast<long>(usable.size());
  const long n_val = std::clamp(std::lround(val_share * n), 1L, n - 2);
  s.val.assign(usable.begin(), usable.begin() + n_val);
  s.train.assign(usable.begin() + n_val, usable.end());
  std::sort(s.val.begin(), s.val.end());
  std::sort(s.train.begin(), s.train.end());
  return s;
}

// --- The command -----------------------------------------------------------------------------------------

namespace {

// The network's rows: z-scored with the training rows' normalisation.
struct ZRows {
  torch::Tensor x_train, y_train, x_val;
  torch::Tensor out_var;  // each joint's variance (rad^2): scales a z-space squared error back to rad^2
};

// Creates --out (and its parents).
void CreateOutputDir(const std::string& out) {
  try {
    fs::create_directories(out);
  } catch (const fs::filesystem_error& e) {
    throw Error("amo fit --out " + out + ": cannot create the directory (" + e.code().message() + ")");
  }
}

// Sets `model`'s normalisation and input ranges from the training rows; returns the rows z-scored with it.
ZRows Normalise(const AmoDataset& ds, const AmoSplit& split, const torch::Tensor& x_train,
                const torch::Tensor& y_train, const torch::Tensor& x_val, AmoModel* model) {
  model->in_mean = x_train.to(torch::kFloat64).mean(0).to(torch::kFloat32);
  model->in_std = ColumnStd(x_train);
  model->out_mean = y_train.to(torch::kFloat64).mean(0).to(torch::kFloat32);
  model->out_std = ColumnStd(y_train);
  ColumnRange(ds.inputs, kAmoInputs, split.train, &model->in_min, &model->in_max);
  ZRows z;
  z.x_train = (x_train - model->in_mean) / model->in_std;
  z.y_train = (y_train - model->out_mean) / model->out_std;
  z.x_val = (x_val - model->in_mean) / model->in_std;
  z.out_var = model->out_std.pow(2);
  return z;
}

// One pass over the training rows in a fresh random order, in minibatches of o.batch; returns the sum over
// rows of the un-normalised loss (rad^2).
double TrainEpoch(const AmoFitOptions& o, const ZRows& z, AmoModel* model, torch::optim::Adam* opt) {
  const long n = z.x_train.size(0);
  model->net->train();
  const torch::Tensor perm = torch::randperm(n, torch::kLong);
  double train_sum = 0;
  for (long start = 0; start < n;) {
    long end = std::min(n, start + o.batch);
    if (n - end == 1) end = n;  // a minibatch of one row cannot be batch-normalised: join it to this one
    const torch::Tensor idx = perm.slice(0, start, end);
    const torch::Tensor target = z.y_train.index_select(0, idx);
    const torch::Tensor err = model->net->forward(z.x_train.index_select(0, idx)) - target;
    const torch::Tensor loss = err.pow(2).mean();
    opt->zero_grad();
    loss.backward();
    opt->step();
    // rad^2: the z-space error scaled back by each joint's std.
    train_sum += (err.detach().pow(2) * z.out_var).mean().item<double>() * (end - start);
    start = end;
  }
  return train_sum;
}

// The held-out rows' mean squared error (rad^2), batch norm in eval mode.
double HeldOutLoss(const ZRows& z, const torch::Tensor& y_val, AmoModel* model) {
  torch::NoGradGuard ng;
  model->net->eval();
  const torch::Tensor pred = model->net->forward(z.x_val) * model->out_std + model->out_mean;
  return (pred - y_val).pow(2).mean().item<double>();
}

// o.epochs epochs with a cosine-decayed learning rate; returns fit.csv (per epoch: training and held-out loss,
// learning rate).
std::string TrainModel(const AmoFitOptions& o, const ZRows& z, const torch::Tensor& y_val, AmoModel* model,
                       torch::optim::Adam* opt, Progress* progress) {
  const long n = z.x_train.size(0);
  std::ostringstream fit_csv;
  fit_csv << "epoch,train_loss,val_loss,lr\n";
  for (int epoch = 0; epoch < o.epochs; ++epoch) {
    const double lr = CosineLr(o.lr, epoch, o.epochs);
    for (auto& group : opt->param_groups()) static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
    const double train_sum = TrainEpoch(o, z, model, opt);
    const double val_loss = HeldOutLoss(z, y_val, model);
    fit_csv << epoch + 1 << "," << Fmt("%.8g", train_sum / n) << "," << Fmt("%.8g", val_loss) << "," << Fmt("%.6g", lr)
            << "\n";
    progress->Update(epoch + 1);
  }
  progress->Finish();
  return fit_csv.str();
}

// Exports: module.pt (TorchScript), module.h5 (folded weights, checked by loading them as AmoModule), then
// fit.csv and ood.csv.
void WriteExports(const AmoFitOptions& o, const AmoSplit& split, const AmoModel& model, const std::string& robot,
                  const std::vector<std::string>& joints, const std::string& fit_csv) {
  std::ostringstream training;
  training << "mimicpool amo fit --data " << o.data << " --epochs " << o.epochs << " --batch " << o.batch << " --lr "
           << o.lr << " --val-share " << o.val_share << " --seed " << o.seed << "; " << split.train.size()
           << " training rows, " << split.val.size() << " held out";
  const std::string pt_path = o.out + "/module.pt", h5_path = o.out + "/module.h5";
  std::ostringstream pt_bytes;
  BuildAmoTorchScript(model).save(pt_bytes);
  WriteTextAtomically(pt_path, pt_bytes.str());
  const AmoModule module(FoldAmoModel(model, robot, joints, training.str()), h5_path);
  module.Save(h5_path);
  WriteTextAtomically(o.out + "/fit.csv", fit_csv);
  WriteTextAtomically(o.out + "/ood.csv", OodCsv(module, joints));
}

// The report: the data, split and training, then held-out errors per joint against predicting the training
// mean.
std::string Report(const AmoFitOptions& o, const AmoDataset& ds, const AmoSplit& split, const AmoModel& model,
                   const std::vector<std::string>& joints, const torch::Tensor& x_val, const torch::Tensor& y_val,
                   const Progress& progress) {
  const ErrorStats fit = Errors(model.Predict(x_val), y_val);
  const ErrorStats base = Errors(model.out_mean.unsqueeze(0).expand_as(y_val), y_val);
  std::ostringstream r;
  r << "AMO module fit: " << o.data << " (robot " << ds.robot << ")\n";
  r << "rows: " << split.total << " in the dataset, " << split.train.size() + split.val.size()
    << " used (solved, not fallen in the hold check; " << split.unsolved << " unsolved, " << split.fell
    << " fell in the hold check)\n";
  r << "split (seed " << o.seed << "): " << split.train.size() << " training, " << split.val.size()
    << " held out (val share " << o.val_share << ")\n";
  r << "training: " << o.epochs << " epochs, batch " << o.batch << ", Adam lr " << o.lr << " cosine to "
    << kMinLrShare * o.lr << ", " << FormatDuration(progress.ElapsedSeconds()) << "\n";
  r << "training command ranges:";
  for (int c = 0; c < kCommands; ++c)
    r << " " << kAmoInputNames[c] << " [" << Fmt("%.3f", model.in_min[c]) << ", " << Fmt("%.3f", model.in_max[c])
      << "]";
  r << "\n\nheld-out error per joint (rad)         module RMSE      max   mean-predictor RMSE      max\n";
  char line[160];
  for (int j = 0; j < kAmoOutputs; ++j) {
    std::snprintf(line, sizeof line, "  %-36s %10.4f %8.4f %22.4f %8.4f\n", joints[j].c_str(), fit.rmse[j],
                  fit.max_abs[j], base.rmse[j], base.max_abs[j]);
    r << line;
  }
  std::snprintf(line, sizeof line, "  %-36s %10.4f %8.4f %22.4f %8.4f\n", "mean over joints", fit.MeanRmse(),
                fit.MeanMax(), base.MeanRmse(), base.MeanMax());
  r << line;
  std::snprintf(line, sizeof line,
                "held-out MSE %.3g rad^2 (mean predictor %.3g); RMSE %.1f%% of the mean predictor's\n", fit.Mse(),
                base.Mse(), 100 * fit.MeanRmse() / base.MeanRmse());
  r << line;
  return r.str();
}

}  // namespace

int AmoFit(const AmoFitOptions& o) {
  CheckOptions(o);
  const AmoDataset ds = ReadAmoDataset(o.data);
  const AmoSplit split = SplitAmoRows(ds, o.val_share, o.seed, o.data);
  const std::vector<std::string> joints(ds.joint_names.begin(), ds.joint_names.begin() + kAmoOutputs);
  CreateOutputDir(o.out);

  torch::set_num_threads(std::max(1, ConfiguredThreads()));
  torch::manual_seed(o.seed);

  // Normalisation from the training rows only.
  const torch::Tensor x_train = Gather(ds.inputs, kAmoInputs, split.train);
  const torch::Tensor y_train = Gather(ds.lower, kAmoOutputs, split.train);
  const torch::Tensor x_val = Gather(ds.inputs, kAmoInputs, split.val);
  const torch::Tensor y_val = Gather(ds.lower, kAmoOutputs, split.val);
  AmoModel model;  // the network is initialised here, from the seed
  const ZRows z = Normalise(ds, split, x_train, y_train, x_val, &model);

  torch::optim::Adam opt(model.net->parameters(), torch::optim::AdamOptions(o.lr));
  Progress progress("amo fit", o.epochs, "epochs");
  const std::string fit_csv = TrainModel(o, z, y_val, &model, &opt, &progress);

  WriteExports(o, split, model, ds.robot, joints, fit_csv);
  const std::string report = Report(o, ds, split, model, joints, x_val, y_val, progress);
  WriteTextAtomically(o.out + "/report.txt", report);
  std::printf("%s\nwrote %s/{module.pt, module.h5, fit.csv, ood.csv, report.txt}\n", report.c_str(), o.out.c_str());
  return 0;
}

}  // namespace mimicpool
