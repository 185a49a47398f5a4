// AMO's module without torch: the MLP `mimicpool amo fit` trains, read from its module.h5 (schema in
// docs/motion_format.md, "AMO module") and evaluated with Eigen in float64. The batch norms are folded into
// the linear layers that precede them, so a forward pass is: z-score the 12 inputs, (linear, leaky ReLU) x3,
// linear, un-z-score the 15 outputs (rad, the robot's joints 0..14).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace mimicpool {

// Everything module.h5 holds, as plain arrays (the trainer fills it, AmoModule checks and evaluates it).
struct AmoModuleParams {
  static constexpr int kFormatVersion = 1;
  struct Layer {
    int inputs = 0, outputs = 0;
    std::vector<double> weight;  // outputs x inputs, row-major (torch's Linear layout), batch norm folded in
    std::vector<double> bias;    // outputs
  };
  std::string robot;                            // robot config name of the dataset
  std::string training;                         // provenance: dataset, rows, epochs, seed (free text)
  std::vector<std::string> input_names;         // kAmoInputNames
  std::vector<std::string> output_names;        // the robot's joints 0..14
  std::vector<double> input_mean, input_std;    // z-scoring of the inputs (std > 0; 1: a constant column)
  std::vector<double> output_mean, output_std;  // the network predicts z-scored outputs
  std::vector<double> input_min, input_max;     // the training rows' range of each input
  std::vector<Layer> layers;                    // leaky ReLU after every layer but the last
  double leaky_relu_slope = 0.01;
};

class AmoModule {
 public:
  // Checks the shapes (12 inputs, 15 outputs, layers that chain) and values (finite, std > 0); errors
  // name `where` (a file) and the field.
  explicit AmoModule(AmoModuleParams params, const std::string& where = "AMO module");
  // Reads module.h5; errors name the file and the field (missing file, another format, wrong shapes).
  static AmoModule Load(const std::string& path);
  // Writes module.h5 atomically.
  void Save(const std::string& path) const;

  // in: kAmoInputs values (height m, torso yaw, pitch, roll rad, 8 arm joints rad); out: kAmoOutputs (rad).
  void Evaluate(const double* in, double* out) const;
  // The first input outside the training rows' range, or -1 when every input is inside it.
  int FirstOutOfRange(const double* in) const;

  const AmoModuleParams& params() const { return p_; }
  const std::vector<std::string>& input_names() const { return p_.input_names; }
  const std::vector<std::string>& output_names() const { return p_.output_names; }
  const std::vector<double>& input_min() const { return p_.input_min; }
  const std::vector<double>& input_max() const { return p_.input_max; }

 private:
  using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  AmoModuleParams p_;
  std::vector<RowMatrix> weights_;
  std::vector<Eigen::VectorXd> biases_;
};

}  // namespace mimicpool
