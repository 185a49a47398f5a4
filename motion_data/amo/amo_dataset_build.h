// `mimicpool amo dataset`: AMO's dataset, built on all cores. Sample i draws a command from AMO's ranges
// and an arm pose from a frame of the arm-motion datasets with its own random stream (seed, i), solves the
// double-support problem and, when solved, holds the pose in MuJoCo. Finished samples go to a journal
// beside the output (OUT.journal) as they complete, so an interrupted run resumes where it stopped and
// gives the same file as an uninterrupted one; the HDF5 is written atomically at the end, with a report of
// the share solved and held, the residuals and the torso range reached (OUT minus .h5 plus _report.txt).
#pragma once

#include <string>
#include <vector>

namespace mimicpool {

struct AmoCommandRanges {
  // AMO's training ranges (paper Table V).
  std::vector<double> height = {0.5, 0.8};    // m
  std::vector<double> roll = {-0.7, 0.7};     // rad
  std::vector<double> pitch = {-0.52, 1.57};  // rad
  std::vector<double> yaw = {-1.57, 1.57};    // rad
  // Throws Error naming the option when a range is not MIN <= MAX with finite values.
  void Check() const;
};

struct AmoDatasetOptions {
  std::string out;
  int samples = 20000;
  std::vector<std::string> arm_motions = {"runs/data/g1_default.h5"};
  unsigned long seed = 1;
  double hold_s = 1.0;
  std::string robot_config = "configs/robots/g1.toml";
  AmoCommandRanges ranges;
  bool restart = false;
  bool reach_scan = true;  // the report's single-axis reach (about 600 solves)
  int stop_after = 0;      // > 0: stop after this many new samples as an interrupt would (tests)
};

int BuildAmoDataset(const AmoDatasetOptions& options);

}  // namespace mimicpool
