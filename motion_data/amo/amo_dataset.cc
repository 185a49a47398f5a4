#include "motion_data/amo/amo_dataset.h"

#include <cmath>
#include <filesystem>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "motion_data/h5_io.h"

namespace mimicpool {

const std::array<const char*, kAmoInputs> kAmoInputNames = {"height_m",
                                                            "torso_yaw",
                                                            "torso_pitch",
                                                            "torso_roll",
                                                            "left_shoulder_pitch_joint",
                                                            "left_shoulder_roll_joint",
                                                            "left_shoulder_yaw_joint",
                                                            "left_elbow_joint",
                                                            "right_shoulder_pitch_joint",
                                                            "right_shoulder_roll_joint",
                                                            "right_shoulder_yaw_joint",
                                                            "right_elbow_joint"};
const std::array<const char*, kAmoResiduals> kAmoResidualNames = {"foot_m", "foot_rot_rad", "torso_rad", "height_m",
                                                                  "com_margin_m"};
const std::array<const char*, 8> kAmoArmInputJoints = {
    "left_shoulder_pitch_joint",  "left_shoulder_roll_joint",  "left_shoulder_yaw_joint",  "left_elbow_joint",
    "right_shoulder_pitch_joint", "right_shoulder_roll_joint", "right_shoulder_yaw_joint", "right_elbow_joint"};

namespace {

using namespace h5;  // NOLINT: this file is written in terms of the HDF5 helpers

constexpr const char* kFormatName = "mimicpool-amo-dataset";

}  // namespace

void AmoDataset::Check(const std::string& where) const {
  const size_t n = rows(), arms = joint_names.size() >= kAmoOutputs ? joint_names.size() - kAmoOutputs : 0;
  if (joint_names.size() <= static_cast<size_t>(kAmoOutputs))
    throw Error(where + ": " + std::to_string(joint_names.size()) +
                " joints; AMO needs the 15 lower-body joints and arms");
  const auto expect = [&](const char* name, size_t size, size_t cols) {
    if (size != n * cols)
      throw Error(where + ": " + name + " holds " + std::to_string(size) + " values, expected " + std::to_string(n) +
                  " rows x " + std::to_string(cols));
  };
  expect("inputs", inputs.size(), kAmoInputs);
  expect("arm_q", arm_q.size(), arms);
  expect("lower", lower.size(), kAmoOutputs);
  expect("residuals", residuals.size(), kAmoResiduals);
  expect("held", held.size(), 1);
}

void WriteAmoDataset(const std::string& path, const AmoDataset& ds) {
  ds.Check(path);
  WriteFormatFile(path, kFormatName, AmoDataset::kFormatVersion, [&](hid_t root, const std::string& where) {
    WriteStringAttribute(root, "robot", ds.robot, where);
    WriteStringListAttribute(root, "joint_names", ds.joint_names, where);
    WriteStringListAttribute(root, "input_names", {kAmoInputNames.begin(), kAmoInputNames.end()}, where);
    WriteStringListAttribute(root, "residual_names", {kAmoResidualNames.begin(), kAmoResidualNames.end()}, where);
    WriteStringAttribute(root, "seed", std::to_string(ds.seed), where);
    WriteStringAttribute(root, "arm_sources", ds.arm_sources, where);
    WriteMatrix(root, "inputs", ds.inputs, kAmoInputs, where);
    WriteMatrix(root, "arm_q", ds.arm_q, ds.joint_names.size() - kAmoOutputs, where);
    WriteMatrix(root, "lower", ds.lower, kAmoOutputs, where);
    WriteMatrix(root, "residuals", ds.residuals, kAmoResiduals, where);
    WriteMatrix(root, "solved", std::vector<double>(ds.solved.begin(), ds.solved.end()), 1, where);
    WriteMatrix(root, "held", std::vector<double>(ds.held.begin(), ds.held.end()), 1, where);
  });
}

AmoDataset ReadAmoDataset(const std::string& path) {
  if (!std::filesystem::exists(path)) throw Error(path + ": no such file (an AMO dataset: mimicpool amo dataset)");
  SilenceHdf5Errors quiet;
  if (H5Fis_hdf5(path.c_str()) <= 0) throw Error(path + ": not an HDF5 file (an AMO dataset: mimicpool amo dataset)");
  Handle file(CheckId(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), path + ": cannot open"), H5Fclose);
  const std::string where = path + ": ";
  Handle root(CheckId(H5Gopen2(file.get(), "/", H5P_DEFAULT), where + "cannot open the root group"), H5Gclose);
  const std::string format = ReadStringAttribute(root.get(), "format", "", where);
  if (format != kFormatName)
    throw Error(where + "format: expected \"" + kFormatName + "\" (an AMO dataset), got \"" + format + "\"");
  const int version =
      ReadIntAttribute(RequireAttribute(root.get(), "format_version", where).get(), where + "format_version");
  if (version != AmoDataset::kFormatVersion)
    throw Error(where + "format_version " + std::to_string(version) + " is not supported (this build reads " +
                std::to_string(AmoDataset::kFormatVersion) + ")");
  AmoDataset ds;
  ds.robot = ReadStringAttribute(root.get(), "robot", "", where);
  ds.joint_names = ReadStrings({RequireAttribute(root.get(), "joint_names", where).get(), true}, where + "joint_names");
  if (ds.joint_names.size() <= static_cast<size_t>(kAmoOutputs))
    throw Error(where + "joint_names: " + std::to_string(ds.joint_names.size()) + " joints, expected more than 15");
  const std::string seed = ReadStringAttribute(root.get(), "seed", "0", where);
  try {
    ds.seed = std::stoull(seed);
  } catch (const std::exception&) {
    throw Error(where + "seed: expected an unsigned integer, got \"" + seed + "\"");
  }
  ds.arm_sources = ReadStringAttribute(root.get(), "arm_sources", "", where);
  hsize_t rows = 0;
  const auto read = [&](const char* name, hsize_t cols, const std::string& meaning) {
    hsize_t r = 0;
    Handle d = OpenMatrix(root.get(), name, cols, meaning, where, &r);
    if (std::string(name) != "inputs" && r != rows)
      throw Error(where + name + ": " + std::to_string(r) + " rows, inputs has " + std::to_string(rows));
    rows = r;
    return ReadMatrix(d.get(), r, cols, where + name);
  };
  ds.inputs = read("inputs", kAmoInputs, "height, torso yaw, pitch, roll, 8 arm joints");
  ds.arm_q = read("arm_q", ds.joint_names.size() - kAmoOutputs, "the arm joints");
  ds.lower = read("lower", kAmoOutputs, "the 15 lower-body joints");
  ds.residuals = read("residuals", kAmoResiduals, "foot, foot rotation, torso, height, CoM margin");
  for (double v : read("solved", 1, "1 solved, 0 not")) {
    if (v != 0 && v != 1) throw Error(where + "solved: expected 0 or 1, got " + std::to_string(v));
    ds.solved.push_back(static_cast<uint8_t>(v));
  }
  for (double v : read("held", 1, "1 held, 0 not, -1 not checked")) {
    if (v != 0 && v != 1 && v != -1) throw Error(where + "held: expected 1, 0 or -1, got " + std::to_string(v));
    ds.held.push_back(static_cast<int8_t>(v));
  }
  for (size_t i = 0; i < ds.inputs.size(); ++i)
    if (!std::isfinite(ds.inputs[i]))
      throw Error(where + "inputs: row " + std::to_string(i / kAmoInputs) + " is not finite");
  ds.Check(path);
  return ds;
}

}  // namespace mimicpool
