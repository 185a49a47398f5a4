#include "envs/tasks/amo/amo_module.h"

#include <cmath>
#include <filesystem>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "motion_data/amo/amo_dataset.h"
#include "motion_data/h5_io.h"

namespace mimicpool {
namespace {

using namespace h5;  // NOLINT: this file is written in terms of the HDF5 helpers

constexpr const char* kFormatName = "mimicpool-amo-module";
constexpr int kMaxLayers = 64;

std::string LayerField(size_t i, const char* what) { return "layer" + std::to_string(i) + "_" + what; }

void CheckVector(const std::vector<double>& v, size_t n, const std::string& what, bool positive) {
  if (v.size() != n) throw Error(what + ": " + std::to_string(v.size()) + " values, expected " + std::to_string(n));
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) throw Error(what + ": value " + std::to_string(i) + " is not finite");
    if (positive && !(v[i] > 0))
      throw Error(what + ": value " + std::to_string(i) + " is " + std::to_string(v[i]) + ", expected > 0");
  }
}

// A column vector (n, 1) dataset.
void WriteVector(hid_t root, const char* name, const std::vector<double>& v, const std::string& where) {
  WriteMatrix(root, name, v, 1, where);
}

std::vector<double> ReadVector(hid_t root, const char* name, hsize_t n, const std::string& meaning,
                               const std::string& where) {
  hsize_t rows = 0;
  Handle d = OpenMatrix(root, name, 1, meaning, where, &rows);
  if (rows != n)
    throw Error(where + name + ": " + std::to_string(rows) + " values, expected " + std::to_string(n) + " (" + meaning +
                ")");
  return ReadMatrix(d.get(), rows, 1, where + name);
}

// The (rows, cols) of a 2-D dataset, checked to exist and be 2-D (the values are then read by OpenMatrix).
void MatrixShape(hid_t root, const std::string& name, const std::string& where, hsize_t dims[2]) {
  const std::string what = where + name;
  const htri_t exists = H5Lexists(root, name.c_str(), H5P_DEFAULT);
  if (exists < 0) Fail(what + ": cannot look up the dataset");
  if (!exists) throw Error(what + ": missing (expected a float64 dataset of shape (outputs, inputs))");
  Handle dset(CheckId(H5Dopen2(root, name.c_str(), H5P_DEFAULT), what + ": not a dataset"), H5Dclose);
  Handle space(CheckId(H5Dget_space(dset.get()), what + ": cannot read the shape"), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank != 2)
    throw Error(what + ": expected a 2-D array (outputs, inputs), got " + std::to_string(rank) + " dimension(s)");
  if (H5Sget_simple_extent_dims(space.get(), dims, nullptr) < 0) Fail(what + ": cannot read the shape");
}

}  // namespace

AmoModule::AmoModule(AmoModuleParams params, const std::string& where) : p_(std::move(params)) {
  const std::string w = where + ": ";
  if (p_.layers.empty()) throw Error(w + "no layers");
  for (size_t i = 0; i < p_.layers.size(); ++i) {
    const AmoModuleParams::Layer& l = p_.layers[i];
    if (i == 0 && l.inputs != kAmoInputs)
      throw Error(w + "layer 0 takes " + std::to_string(l.inputs) + " inputs, AMO's module takes " +
                  std::to_string(kAmoInputs) + " (height, torso yaw, pitch, roll, 8 arm joints)");
    if (i > 0 && l.inputs != p_.layers[i - 1].outputs)
      throw Error(w + "layer " + std::to_string(i) + " takes " + std::to_string(l.inputs) + " inputs, layer " +
                  std::to_string(i - 1) + " gives " + std::to_string(p_.layers[i - 1].outputs));
    if (i + 1 == p_.layers.size() && l.outputs != kAmoOutputs)
      throw Error(w + "the last layer (" + std::to_string(i) + ") gives " + std::to_string(l.outputs) +
                  " outputs, AMO's module gives " + std::to_string(kAmoOutputs) + " (legs and waist)");
    if (l.outputs <= 0) throw Error(w + "layer " + std::to_string(i) + " has no outputs");
    CheckVector(l.weight, static_cast<size_t>(l.outputs) * l.inputs, w + LayerField(i, "weight"), false);
    CheckVector(l.bias, l.outputs, w + LayerField(i, "bias"), false);
  }
  CheckVector(p_.input_mean, kAmoInputs, w + "input_mean", false);
  CheckVector(p_.input_std, kAmoInputs, w + "input_std", true);
  CheckVector(p_.output_mean, kAmoOutputs, w + "output_mean", false);
  CheckVector(p_.output_std, kAmoOutputs, w + "output_std", true);
  CheckVector(p_.input_min, kAmoInputs, w + "input_min", false);
  CheckVector(p_.input_max, kAmoInputs, w + "input_max", false);
  if (!std::isfinite(p_.leaky_relu_slope)) throw Error(w + "leaky_relu_slope: not finite");
  const std::vector<std::string> expected_inputs(kAmoInputNames.begin(), kAmoInputNames.end());
  if (p_.input_names != expected_inputs) {
    std::string got;
    for (const std::string& n : p_.input_names) got += (got.empty() ? "" : ", ") + n;
    throw Error(w + "input_names: expected AMO's " + std::to_string(kAmoInputs) + " inputs (" + kAmoInputNames[0] +
                ", " + kAmoInputNames[1] + ", ...), got [" + got + "]");
  }
  if (p_.output_names.size() != static_cast<size_t>(kAmoOutputs))
    throw Error(w + "output_names: " + std::to_string(p_.output_names.size()) + " names, expected " +
                std::to_string(kAmoOutputs));
  for (int i = 0; i < kAmoInputs; ++i)
    if (p_.input_min[i] > p_.input_max[i])
      throw Error(w + "input_min: " + p_.input_names[i] + "'s minimum " + std::to_string(p_.input_min[i]) +
                  " is above its maximum " + std::to_string(p_.input_max[i]));
  for (const AmoModuleParams::Layer& l : p_.layers) {
    weights_.push_back(Eigen::Map<const RowMatrix>(l.weight.data(), l.outputs, l.inputs));
    biases_.push_back(Eigen::Map<const Eigen::VectorXd>(l.bias.data(), l.outputs));
  }
}

void AmoModule::Evaluate(const double* in, double* out) const {
  Eigen::VectorXd x(kAmoInputs);
  for (int i = 0; i < kAmoInputs; ++i) x[i] = (in[i] - p_.input_mean[i]) / p_.input_std[i];
  const double slope = p_.leaky_relu_slope;
  for (size_t i = 0; i < weights_.size(); ++i) {
    Eigen::VectorXd y = weights_[i] * x + biases_[i];
    if (i + 1 < weights_.size()) y = y.unaryExpr([slope](double v) { return v >= 0 ? v : slope * v; });
    x.swap(y);
  }
  for (int j = 0; j < kAmoOutputs; ++j) out[j] = x[j] * p_.output_std[j] + p_.output_mean[j];
}

int AmoModule::FirstOutOfRange(const double* in) const {
  for (int i = 0; i < kAmoInputs; ++i)
    if (!(in[i] >= p_.input_min[i] && in[i] <= p_.input_max[i])) return i;
  return -1;
}

void AmoModule::Save(const std::string& path) const {
  WriteFormatFile(path, kFormatName, AmoModuleParams::kFormatVersion, [&](hid_t root, const std::string& where) {
    WriteStringAttribute(root, "robot", p_.robot, where);
    WriteStringAttribute(root, "training", p_.training, where);
    WriteStringListAttribute(root, "input_names", p_.input_names, where);
    WriteStringListAttribute(root, "output_names", p_.output_names, where);
    WriteStringAttribute(root, "activation", "leaky_relu", where);
    WriteDoubleAttribute(root, "leaky_relu_slope", p_.leaky_relu_slope, where);
    WriteInt32Attribute(root, "layers", static_cast<int32_t>(p_.layers.size()), where);
    WriteVector(root, "input_mean", p_.input_mean, where);
    WriteVector(root, "input_std", p_.input_std, where);
    WriteVector(root, "output_mean", p_.output_mean, where);
    WriteVector(root, "output_std", p_.output_std, where);
    WriteVector(root, "input_min", p_.input_min, where);
    WriteVector(root, "input_max", p_.input_max, where);
    for (size_t i = 0; i < p_.layers.size(); ++i) {
      WriteMatrix(root, LayerField(i, "weight").c_str(), p_.layers[i].weight, p_.layers[i].inputs, where);
      WriteVector(root, LayerField(i, "bias").c_str(), p_.layers[i].bias, where);
    }
  });
}

AmoModule AmoModule::Load(const std::string& path) {
  if (!std::filesystem::exists(path)) throw Error(path + ": no such file (an AMO module: mimicpool amo fit)");
  SilenceHdf5Errors quiet;
  if (H5Fis_hdf5(path.c_str()) <= 0) throw Error(path + ": not an HDF5 file (an AMO module: mimicpool amo fit)");
  Handle file(CheckId(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), path + ": cannot open"), H5Fclose);
  const std::string where = path + ": ";
  Handle root(CheckId(H5Gopen2(file.get(), "/", H5P_DEFAULT), where + "cannot open the root group"), H5Gclose);
  const std::string format = ReadStringAttribute(root.get(), "format", "", where);
  if (format != kFormatName)
    throw Error(where + "format: expected \"" + kFormatName + "\" (an AMO module: mimicpool amo fit), got \"" + format +
                "\"");
  const int version =
      ReadIntAttribute(RequireAttribute(root.get(), "format_version", where).get(), where + "format_version");
  if (version != AmoModuleParams::kFormatVersion)
    throw Error(where + "format_version " + std::to_string(version) + " is not supported (this build reads " +
                std::to_string(AmoModuleParams::kFormatVersion) + ")");
  const std::string activation = ReadStringAttribute(root.get(), "activation", "leaky_relu", where);
  if (activation != "leaky_relu")
    throw Error(where + "activation: expected \"leaky_relu\", got \"" + activation + "\"");
  AmoModuleParams p;
  p.robot = ReadStringAttribute(root.get(), "robot", "", where);
  p.training = ReadStringAttribute(root.get(), "training", "", where);
  p.input_names = ReadStrings({RequireAttribute(root.get(), "input_names", where).get(), true}, where + "input_names");
  p.output_names =
      ReadStrings({RequireAttribute(root.get(), "output_names", where).get(), true}, where + "output_names");
  p.leaky_relu_slope =
      ReadDoubleAttribute(RequireAttribute(root.get(), "leaky_relu_slope", where).get(), where + "leaky_relu_slope");
  const int layers = ReadIntAttribute(RequireAttribute(root.get(), "layers", where).get(), where + "layers");
  if (layers < 1 || layers > kMaxLayers)
    throw Error(where + "layers: " + std::to_string(layers) + ", expected 1 to " + std::to_string(kMaxLayers));
  p.input_mean = ReadVector(root.get(), "input_mean", kAmoInputs, "the inputs' training mean", where);
  p.input_std = ReadVector(root.get(), "input_std", kAmoInputs, "the inputs' training std", where);
  p.output_mean = ReadVector(root.get(), "output_mean", kAmoOutputs, "the outputs' training mean", where);
  p.output_std = ReadVector(root.get(), "output_std", kAmoOutputs, "the outputs' training std", where);
  p.input_min = ReadVector(root.get(), "input_min", kAmoInputs, "the inputs' training minimum", where);
  p.input_max = ReadVector(root.get(), "input_max", kAmoInputs, "the inputs' training maximum", where);
  for (int i = 0; i < layers; ++i) {
    const std::string wname = LayerField(i, "weight");
    hsize_t dims[2] = {0, 0};
    MatrixShape(root.get(), wname, where, dims);
    AmoModuleParams::Layer l;
    if (dims[0] == 0 || dims[1] == 0 || dims[0] > kMaxValues / dims[1])
      throw Error(where + wname + ": implausible shape (" + std::to_string(dims[0]) + ", " + std::to_string(dims[1]) +
                  ")");
    l.outputs = static_cast<int>(dims[0]);
    l.inputs = static_cast<int>(dims[1]);
    // The shape check comes before reading the values, so a wrong module says which layer is wrong.
    if (i == 0 && l.inputs != kAmoInputs)
      throw Error(where + "layer 0 takes " + std::to_string(l.inputs) + " inputs, AMO's module takes " +
                  std::to_string(kAmoInputs) + " (height, torso yaw, pitch, roll, 8 arm joints)");
    hsize_t rows = 0;
    Handle d = OpenMatrix(root.get(), wname.c_str(), dims[1], "the layer's inputs", where, &rows);
    l.weight = ReadMatrix(d.get(), rows, dims[1], where + wname);
    l.bias = ReadVector(root.get(), LayerField(i, "bias").c_str(), dims[0], "one per output of the layer", where);
    p.layers.push_back(std::move(l));
  }
  return AmoModule(std::move(p), path);
}

}  // namespace mimicpool
