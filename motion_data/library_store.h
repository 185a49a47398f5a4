// Where the motion library's derived clips live: derived clip by clip from the dataset files (never the whole
// dataset in memory), and, with a share folder (a RAM file system such as /dev/shm), kept as one file that every
// process of the machine maps read-only. 2 ranks, 8 ranks or 8 evaluations of the same datasets then hold one copy
// of the library: 40 hours of motion are about 1.2 GB per machine, not per process.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "envs/robot/robot.h"
#include "motion_data/motion_kinematics.h"

namespace mimicpool {

struct ClipInfo {
  std::string name, source, split, label, dataset;
  std::vector<std::string> tags;
  double weight = 1, duration = 0;
  int num_frames = 0;  // at the control rate
  // What the clip says of itself (duration and frames come with its derived kinematics: Complete).
  static ClipInfo Of(const MotionClip& clip, const std::string& dataset);
  void Complete(const ClipKinematics& k);
};

struct LibraryClips {
  std::vector<ClipKinematics> clips;
  std::vector<ClipInfo> infos;
  bool derived = false;  // this process derived them (false: mapped from a file another process wrote)
};

// The clips of the selected splits (all if `splits` is empty) of the dataset files, in file and clip order.
// `share_dir` empty: derived into this process's memory. Otherwise through the file
// `share_dir/mimicpool-library-<key>.bin`, keyed by what the clips are derived from (each dataset file's checksum,
// or its size and time; the robot model; the rate, smoothing and splits): the first process derives and writes it
// (others wait on its lock), the rest map it and read no dataset. The last process of a file to unmap it removes
// it, and files that no process holds (left by a killed run) are removed when a new one is written.
LibraryClips LoadLibraryClips(const Robot& robot, const std::vector<std::string>& paths,
                              const KinematicsOptions& kinematics, const std::vector<std::string>& splits,
                              const std::string& share_dir = "");

// The folder a share_dir setting names: "auto" is /dev/shm when it is a writable folder (else ""), anything else
// itself.
std::string ResolveShareDir(const std::string& setting);

}  // namespace mimicpool
