// The AMO dataset (`mimicpool amo dataset`): commands, arm poses and the solved lower-body joint angles of
// AMO's double-support problem, one row per sample, as an HDF5 file (schema in docs/motion_format.md,
// "AMO dataset"). Angles in rad, heights in m; the torso orientation is roll-pitch-yaw of torso_link in the
// world frame (quat::FromRollPitchYaw, w-first quaternions underneath).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace mimicpool {

// The module's input, in AMO's order: height command, torso yaw, pitch, roll, then 8 arm joints.
constexpr int kAmoInputs = 12;
constexpr int kAmoOutputs = 15;  // legs (12), waist yaw, roll, pitch: the robot's joints 0..14
constexpr int kAmoResiduals = 5;
extern const std::array<const char*, kAmoInputs> kAmoInputNames;
extern const std::array<const char*, kAmoResiduals> kAmoResidualNames;
// The robot's joints whose angles are the module's 8 arm inputs (shoulder pitch, roll, yaw, elbow; left
// then right). Looked up by these names, so a robot with other arm joints is refused.
extern const std::array<const char*, 8> kAmoArmInputJoints;

struct AmoDataset {
  static constexpr int kFormatVersion = 1;
  std::string robot;                     // robot config name
  std::vector<std::string> joint_names;  // the robot's joints (lower 15 first)
  uint64_t seed = 0;                     // samples are drawn from (seed, row index): a resumed run is the same
  std::string arm_sources;               // the motion datasets the arm poses came from
  // Per row (rows() of each):
  std::vector<double> inputs;     // rows x kAmoInputs
  std::vector<double> arm_q;      // rows x (joints - 15): every arm joint the solve held fixed
  std::vector<double> lower;      // rows x kAmoOutputs: the solution
  std::vector<double> residuals;  // rows x kAmoResiduals (kAmoResidualNames)
  std::vector<uint8_t> solved;    // 1: within the solver's tolerances
  std::vector<int8_t> held;       // 1 held, 0 fell or drifted in the hold check, -1 not checked (unsolved)
  size_t rows() const { return solved.size(); }
  // Throws Error naming `where` when the arrays do not agree with rows() and the joint count.
  void Check(const std::string& where) const;
};

// Atomic (temporary file renamed). Errors name the file.
void WriteAmoDataset(const std::string& path, const AmoDataset& dataset);
// Errors name the file and the field: missing file, another format, mis-shaped arrays.
AmoDataset ReadAmoDataset(const std::string& path);

}  // namespace mimicpool
