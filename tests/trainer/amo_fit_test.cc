// AMO's module (`mimicpool amo fit`): it learns a synthetic AMO dataset far better than the mean predictor,
// module.pt reproduces the trained network and the torch-free AmoModule (module.h5) reproduces module.pt,
// and bad datasets, options and module files are refused with errors that name them.
#include "trainer/torch/amo_fit.h"

#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <random>
#include <sstream>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/robot/robot_config.h"
#include "envs/tasks/amo/amo_module.h"
#include "motion_data/amo/amo_dataset.h"
#include "motion_data/h5_io.h"
#include "motion_data/motion_dataset.h"
#include "test_util.h"
#include "trainer/trainer.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::ReadFile;
using ::mimicpool::testing::RunCommand;
using ::mimicpool::testing::TempDir;

// The synthetic "solution": smooth functions of the commands and arms with fixed random coefficients.
double SyntheticLower(int j, const double* in) {
  std::mt19937_64 rng(100 + j);
  std::uniform_real_distribution<double> u(-1, 1);
  double c[6];
  for (double& v : c) v = u(rng);
  return c[0] * 3 * (in[0] - 0.65) + c[1] * std::sin(in[1]) + c[2] * in[2] + 0.3 * c[3] * in[2] * in[2] + c[4] * in[3] +
         0.1 * c[5] * in[4 + j % 8];
}

// `rows` rows of the G1's AMO dataset: every 10th unsolved and every 10th (offset 5) fell in the hold check,
// both with wild lower-body angles that would ruin a fit that used them; the right elbow never moves (a
// constant input column).
AmoDataset SyntheticDataset(size_t rows, uint64_t seed = 5) {
  const RobotConfig rc = LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig());
  AmoDataset ds;
  ds.robot = rc.name;
  ds.joint_names = rc.joint_names;
  ds.seed = seed;
  const size_t arms = ds.joint_names.size() - kAmoOutputs;
  std::vector<size_t> arm_cols;
  for (const char* name : kAmoArmInputJoints)
    arm_cols.push_back(std::find(ds.joint_names.begin(), ds.joint_names.end(), name) - ds.joint_names.begin() -
                       kAmoOutputs);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (size_t r = 0; r < rows; ++r) {
    double in[kAmoInputs] = {0.5 + 0.3 * u(rng), 3.14 * (u(rng) - 0.5), -0.52 + 2.09 * u(rng), 1.4 * (u(rng) - 0.5)};
    for (int k = 0; k < 8; ++k) in[4 + k] = k == 7 ? 0.3 : 2 * u(rng) - 1;
    ds.inputs.insert(ds.inputs.end(), in, in + kAmoInputs);
    std::vector<double> arm_q(arms, 0.0);
    for (int k = 0; k < 8; ++k) arm_q[arm_cols[k]] = in[4 + k];
    ds.arm_q.insert(ds.arm_q.end(), arm_q.begin(), arm_q.end());
    const bool unsolved = r % 10 == 0, fell = r % 10 == 5;
    for (int j = 0; j < kAmoOutputs; ++j) ds.lower.push_back(unsolved || fell ? 5.0 : SyntheticLower(j, in));
    ds.residuals.insert(ds.residuals.end(), kAmoResiduals, unsolved ? 0.1 : 1e-6);
    ds.solved.push_back(unsolved ? 0 : 1);
    ds.held.push_back(unsolved ? -1 : fell ? 0 : 1);
  }
  return ds;
}

AmoFitOptions Options(const std::string& data, const std::string& out) {
  AmoFitOptions o;
  o.data = data;
  o.out = out;
  o.epochs = 30;
  o.batch = 64;
  o.lr = 3e-3;
  o.val_share = 0.2;
  o.seed = 3;
  return o;
}

// AmoModule on each row of x [B, 12] -> [B, 15].
torch::Tensor EvaluateRows(const AmoModule& m, const torch::Tensor& x) {
  torch::Tensor in = x.to(torch::kFloat64).contiguous();
  torch::Tensor out = torch::empty({x.size(0), kAmoOutputs}, torch::kFloat64);
  for (long b = 0; b < x.size(0); ++b)
    m.Evaluate(in.data_ptr<double>() + b * kAmoInputs, out.data_ptr<double>() + b * kAmoOutputs);
  return out;
}

// Random raw inputs around the dataset's ranges (some outside them).
torch::Tensor RandomInputs(long batch) {
  torch::Tensor x = torch::rand({batch, kAmoInputs}, torch::kFloat64) * 2 - 1;
  x.select(1, 0).mul_(0.2).add_(0.65);
  return x;
}

double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  return (a.to(torch::kFloat64) - b.to(torch::kFloat64)).abs().max().item<double>();
}

class AmoFitTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = ::mimicpool::testing::FreshSuiteDir("amo_fit");
    data_ = root_ + "/amo.h5";
    WriteAmoDataset(data_, SyntheticDataset(500));
    out_ = root_ + "/fit";
    ASSERT_EQ(AmoFit(Options(data_, out_)), 0);
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static std::string root_, data_, out_;
};
std::string AmoFitTest::root_, AmoFitTest::data_, AmoFitTest::out_;

TEST_F(AmoFitTest, HeldOutErrorIsFarBelowTheMeanPredictors) {
  // Recomputed here from module.h5 and the dataset, independently of the report's numbers.
  const AmoDataset ds = ReadAmoDataset(data_);
  const AmoModule m = AmoModule::Load(out_ + "/module.h5");
  const AmoSplit split = SplitAmoRows(ds, 0.2, 3, data_);
  EXPECT_EQ(split.unsolved, 50u);
  EXPECT_EQ(split.fell, 50u);
  EXPECT_EQ(split.train.size() + split.val.size(), 400u);
  EXPECT_EQ(split.val.size(), 80u);
  for (size_t r : split.train) EXPECT_TRUE(ds.solved[r] == 1 && ds.held[r] == 1) << r;
  for (size_t r : split.val) EXPECT_TRUE(ds.solved[r] == 1 && ds.held[r] == 1) << r;
  for (size_t r : split.val) EXPECT_FALSE(std::binary_search(split.train.begin(), split.train.end(), r)) << r;

  std::vector<double> mean(kAmoOutputs, 0.0);
  for (size_t r : split.train)
    for (int j = 0; j < kAmoOutputs; ++j) mean[j] += ds.lower[r * kAmoOutputs + j] / split.train.size();
  double se_fit = 0, se_base = 0;
  double out[kAmoOutputs];
  for (size_t r : split.val) {
    m.Evaluate(&ds.inputs[r * kAmoInputs], out);
    for (int j = 0; j < kAmoOutputs; ++j) {
      const double y = ds.lower[r * kAmoOutputs + j];
      se_fit += (out[j] - y) * (out[j] - y);
      se_base += (mean[j] - y) * (mean[j] - y);
    }
  }
  const double rmse_fit = std::sqrt(se_fit / (split.val.size() * kAmoOutputs));
  const double rmse_base = std::sqrt(se_base / (split.val.size() * kAmoOutputs));
  EXPECT_LT(rmse_fit, 0.25 * rmse_base) << "module " << rmse_fit << " rad, mean predictor " << rmse_base << " rad";

  // The module knows its training ranges, and its names.
  EXPECT_EQ(m.input_names()[0], "height_m");
  EXPECT_EQ(m.output_names(), std::vector<std::string>(ds.joint_names.begin(), ds.joint_names.begin() + 15));
  EXPECT_GT(m.input_min()[0], 0.49);
  EXPECT_LT(m.input_max()[0], 0.81);
  EXPECT_EQ(m.input_min()[11], m.input_max()[11]);  // the constant right elbow: only centred
  EXPECT_EQ(m.params().input_std[11], 1.0);
  EXPECT_EQ(m.params().input_mean[11], static_cast<double>(0.3f));
  std::vector<double> in(ds.inputs.begin() + split.train[0] * kAmoInputs,
                         ds.inputs.begin() + (split.train[0] + 1) * kAmoInputs);
  EXPECT_EQ(m.FirstOutOfRange(in.data()), -1);
  in[2] = 2.5;  // torso pitch beyond the training range
  EXPECT_EQ(m.FirstOutOfRange(in.data()), 2);
}

TEST_F(AmoFitTest, WritesTheCurveTheSweepAndTheReport) {
  const std::string csv = ReadFile(out_ + "/fit.csv");
  std::istringstream lines(csv);
  std::string line;
  std::getline(lines, line);
  EXPECT_EQ(line, "epoch,train_loss,val_loss,lr");
  std::vector<double> val;
  while (std::getline(lines, line)) val.push_back(std::stod(line.substr(line.find(',', line.find(',') + 1) + 1)));
  ASSERT_EQ(val.size(), 30u);
  EXPECT_LT(val.back(), 0.25 * val.front());

  const std::string ood = ReadFile(out_ + "/ood.csv");
  std::istringstream ood_lines(ood);
  std::getline(ood_lines, line);
  EXPECT_EQ(line.rfind("command,value,in_range,left_hip_pitch_joint", 0), 0u) << line;
  int rows = 0, in_range = 0, height_rows = 0;
  while (std::getline(ood_lines, line)) {
    std::vector<std::string> fields;
    std::istringstream row(line);
    for (std::string f; std::getline(row, f, ',');) fields.push_back(f);
    ASSERT_EQ(fields.size(), 3u + kAmoOutputs) << line;
    ++rows;
    in_range += fields[2] == "1";
    height_rows += fields[0] == "height_m";
  }
  EXPECT_EQ(rows, 4 * 41);
  EXPECT_EQ(height_rows, 41);
  EXPECT_GT(in_range, 4 * 20);
  EXPECT_LT(in_range, 4 * 41);

  const std::string report = ReadFile(out_ + "/report.txt");
  EXPECT_NE(report.find("500 in the dataset, 400 used"), std::string::npos) << report;
  EXPECT_NE(report.find("50 unsolved, 50 fell"), std::string::npos) << report;
  EXPECT_NE(report.find("320 training, 80 held out"), std::string::npos) << report;
  EXPECT_NE(report.find("waist_pitch_joint"), std::string::npos) << report;
  EXPECT_NE(report.find("mean over joints"), std::string::npos) << report;
}

TEST_F(AmoFitTest, TorchFreeModuleMatchesTheTorchScriptOne) {
  torch::NoGradGuard ng;
  torch::jit::Module pt = torch::jit::load(out_ + "/module.pt");
  const AmoModule h5 = AmoModule::Load(out_ + "/module.h5");
  torch::manual_seed(1);
  for (long batch : {1L, 7L, 256L}) {
    const torch::Tensor x = RandomInputs(batch);
    const torch::Tensor y = pt.forward({x.to(torch::kFloat32)}).toTensor();
    ASSERT_EQ(y.sizes(), (std::vector<int64_t>{batch, kAmoOutputs}));
    EXPECT_LT(MaxAbsDiff(EvaluateRows(h5, x), y), 1e-5) << "batch " << batch;
  }
}

// A network with non-trivial batch-norm statistics and affine parameters and normalisation, so that a
// folding or scaling mistake shows.
AmoModel RandomModel() {
  torch::manual_seed(17);
  AmoModel m;
  m.in_mean = torch::randn({kAmoInputs}) * 0.3;
  m.in_std = torch::rand({kAmoInputs}) + 0.2;
  m.out_mean = torch::randn({kAmoOutputs}) * 0.5;
  m.out_std = torch::rand({kAmoOutputs}) * 0.4 + 0.05;
  m.in_min.assign(kAmoInputs, -1.0);
  m.in_max.assign(kAmoInputs, 1.0);
  m.net->train();
  torch::NoGradGuard ng;
  for (int i = 0; i < 20; ++i) m.net->forward(torch::randn({64, kAmoInputs}) * 2 + 0.5);
  for (const auto& bn : m.net->norms()) {
    bn->weight.uniform_(0.5, 1.5);
    bn->bias.uniform_(-0.3, 0.3);
  }
  return m;
}

TEST(AmoExport, TorchScriptAndFoldedWeightsMatchTheTrainedNetwork) {
  torch::NoGradGuard ng;
  AmoModel model = RandomModel();
  std::stringstream bytes;
  BuildAmoTorchScript(model).save(bytes);
  torch::jit::Module pt = torch::jit::load(bytes);
  TempDir dir;
  std::vector<std::string> joints;
  for (int j = 0; j < kAmoOutputs; ++j) joints.push_back("joint" + std::to_string(j));
  AmoModule(FoldAmoModel(model, "g1", joints, "test"), "test").Save(dir.Path("module.h5"));
  const AmoModule h5 = AmoModule::Load(dir.Path("module.h5"));
  EXPECT_EQ(h5.output_names(), joints);
  EXPECT_EQ(h5.params().robot, "g1");
  torch::manual_seed(2);
  for (long batch : {1L, 5L, 128L}) {
    const torch::Tensor x = RandomInputs(batch);
    const torch::Tensor trained = model.Predict(x);
    const torch::Tensor y = pt.forward({x.to(torch::kFloat32)}).toTensor();
    EXPECT_LT(MaxAbsDiff(y, trained), 1e-5) << "batch " << batch;
    EXPECT_LT(MaxAbsDiff(EvaluateRows(h5, x), y), 1e-5) << "batch " << batch;
  }
  // Eval mode means the running statistics: a batch of one is not normalised by itself.
  const torch::Tensor x = RandomInputs(4);
  EXPECT_LT(MaxAbsDiff(pt.forward({x.slice(0, 2, 3).to(torch::kFloat32)}).toTensor(),
                       pt.forward({x.to(torch::kFloat32)}).toTensor().slice(0, 2, 3)),
            1e-6);
}

TEST(AmoFitErrors, RefusesTooFewSolvedRowsAndBadOptions) {
  TempDir dir;
  AmoDataset ds = SyntheticDataset(40);
  for (size_t r = 0; r < 25; ++r) {
    ds.solved[r] = 0;
    ds.held[r] = -1;
  }
  WriteAmoDataset(dir.Path("few.h5"), ds);
  std::string e = ErrorOf([&] { AmoFit(Options(dir.Path("few.h5"), dir.Path("out"))); });
  EXPECT_NE(e.find("few.h5"), std::string::npos) << e;
  EXPECT_NE(e.find("usable rows"), std::string::npos) << e;
  EXPECT_NE(e.find("at least 20"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(dir.Path("out/module.pt")));

  WriteAmoDataset(dir.Path("ok.h5"), SyntheticDataset(40));
  const auto option_error = [&](const std::function<void(AmoFitOptions&)>& change) {
    AmoFitOptions o = Options(dir.Path("ok.h5"), dir.Path("out"));
    change(o);
    return ErrorOf([&] { AmoFit(o); });
  };
  EXPECT_NE(option_error([](AmoFitOptions& o) { o.val_share = 0; }).find("amo fit --val-share"), std::string::npos);
  EXPECT_NE(option_error([](AmoFitOptions& o) { o.val_share = 1; }).find("amo fit --val-share"), std::string::npos);
  EXPECT_NE(option_error([](AmoFitOptions& o) { o.epochs = 0; }).find("amo fit --epochs"), std::string::npos);
  EXPECT_NE(option_error([](AmoFitOptions& o) { o.batch = 1; }).find("amo fit --batch"), std::string::npos);
  EXPECT_NE(option_error([](AmoFitOptions& o) { o.lr = 0; }).find("amo fit --lr"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir.Path("out")));

  e = option_error([&](AmoFitOptions& o) { o.data = dir.Path("missing.h5"); });
  EXPECT_NE(e.find("missing.h5: no such file"), std::string::npos) << e;
}

// Replaces module.h5's layer-0 weights by a (512, 10) matrix, as a module trained for other inputs has.
void WriteTenInputLayer(const std::string& path) {
  h5::SilenceHdf5Errors quiet;
  h5::Handle file(h5::CheckId(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), path), H5Fclose);
  h5::CheckOk(H5Ldelete(file.get(), "layer0_weight", H5P_DEFAULT), path);
  h5::WriteMatrix(file.get(), "layer0_weight", std::vector<double>(512 * 10, 0.01), 10, path);
}

TEST(AmoModuleErrors, NameTheFileAndTheField) {
  TempDir dir;
  std::vector<std::string> joints(kAmoOutputs, "j");
  const AmoModuleParams good = FoldAmoModel(RandomModel(), "g1", joints, "test");
  AmoModule(good).Save(dir.Path("module.h5"));

  fs::copy_file(dir.Path("module.h5"), dir.Path("ten.h5"));
  WriteTenInputLayer(dir.Path("ten.h5"));
  std::string e = ErrorOf([&] { AmoModule::Load(dir.Path("ten.h5")); });
  EXPECT_NE(e.find("ten.h5: layer 0 takes 10 inputs, AMO's module takes 12"), std::string::npos) << e;

  AmoModuleParams p = good;
  p.layers.back().outputs = 14;
  p.layers.back().weight.resize(14 * p.layers.back().inputs);
  p.layers.back().bias.resize(14);
  e = ErrorOf([&] { AmoModule(p, "x.h5"); });
  EXPECT_NE(e.find("x.h5: the last layer (3) gives 14 outputs, AMO's module gives 15"), std::string::npos) << e;
  p = good;
  p.input_std[3] = 0;
  e = ErrorOf([&] { AmoModule(p, "x.h5"); });
  EXPECT_NE(e.find("x.h5: input_std: value 3 is"), std::string::npos) << e;
  p = good;
  std::swap(p.input_names[1], p.input_names[2]);
  e = ErrorOf([&] { AmoModule(p, "x.h5"); });
  EXPECT_NE(e.find("x.h5: input_names"), std::string::npos) << e;

  e = ErrorOf([&] { AmoModule::Load(dir.Path("missing.h5")); });
  EXPECT_NE(e.find("missing.h5: no such file"), std::string::npos) << e;
  ::mimicpool::testing::WriteFile(dir.Path("text.h5"), "not hdf5\n");
  e = ErrorOf([&] { AmoModule::Load(dir.Path("text.h5")); });
  EXPECT_NE(e.find("text.h5: not an HDF5 file"), std::string::npos) << e;

  // Other mimicpool files: a motion dataset, an AMO dataset.
  MotionDataset motions;
  motions.robot = "g1";
  motions.joint_names = {"a", "b"};
  WriteDataset(dir.Path("motions.h5"), motions);
  e = ErrorOf([&] { AmoModule::Load(dir.Path("motions.h5")); });
  EXPECT_NE(e.find("motions.h5: format: expected \"mimicpool-amo-module\""), std::string::npos) << e;
  EXPECT_NE(e.find("mimicpool-motion"), std::string::npos) << e;
  WriteAmoDataset(dir.Path("amo.h5"), SyntheticDataset(3));
  e = ErrorOf([&] { AmoModule::Load(dir.Path("amo.h5")); });
  EXPECT_NE(e.find("amo.h5: format: expected \"mimicpool-amo-module\""), std::string::npos) << e;
  // ... and the other way round: a module is not a dataset.
  e = ErrorOf([&] { AmoFit(Options(dir.Path("module.h5"), dir.Path("out"))); });
  EXPECT_NE(e.find("module.h5: format: expected \"mimicpool-amo-dataset\""), std::string::npos) << e;
}

TEST(AmoFitCli, FitsAndRefusesFromTheCommandLine) {
  TempDir dir;
  WriteAmoDataset(dir.Path("amo.h5"), SyntheticDataset(60));
  const std::string bin = MIMICPOOL_BINARY;
  std::string out;
  ASSERT_EQ(
      RunCommand(bin + " amo fit --data " + dir.Path("amo.h5") + " --out " + dir.Path("fit") + " --epochs 2 --batch 16",
                 &out),
      0)
      << out;
  EXPECT_NE(out.find("amo fit: 2 epochs in"), std::string::npos) << out;  // the progress line's summary
  EXPECT_NE(out.find("mean over joints"), std::string::npos) << out;
  for (const char* f : {"module.pt", "module.h5", "fit.csv", "ood.csv", "report.txt"})
    EXPECT_TRUE(fs::exists(dir.Path("fit") + "/" + f)) << f;
  EXPECT_NE(
      RunCommand(bin + " amo fit --data " + dir.Path("amo.h5") + " --out " + dir.Path("fit2") + " --val-share 1", &out),
      0);
  EXPECT_NE(out.find("amo fit --val-share"), std::string::npos) << out;
}

}  // namespace
}  // namespace mimicpool
