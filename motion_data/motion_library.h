// The motion library: clips of one or more datasets, derived at the control rate and held compactly
// (float32), answering "the reference at time t" for any (clip, t), and sampling clips by
// weight x difficulty (TWIST's adaptive sampling), and start times within a clip (segment_sampler.h).
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "motion_data/motion_clip.h"
#include "motion_data/body_chain.h"
#include "motion_data/library_store.h"
#include "motion_data/motion_kinematics.h"
#include "motion_data/segment_sampler.h"

namespace mimicpool {

struct MotionLibraryOptions {
  KinematicsOptions kinematics;
  std::vector<std::string> splits;  // keep only clips of these splits; empty = all
  // TWIST's difficulty: starts at `difficulty_init`, x`difficulty_up` after an episode that completed at
  // most `fail_fraction` of its clip, x`difficulty_down` after one that completed at least
  // `success_fraction`; clamped to [difficulty_min, difficulty_max].
  double difficulty_init = 9.0, difficulty_min = 1.0, difficulty_max = 9.0;
  double difficulty_up = 1.01, difficulty_down = 0.99;
  double fail_fraction = 0.5, success_fraction = 0.95;
  // Training episodes start at least this long before a clip's end (s).
  double start_margin_s = 1.0;
  SegmentOptions segments;  // where in the clip (off: uniform)
  // Load() through one file in this folder that the processes of the machine share (library_store.h); empty:
  // each process derives its own copy.
  std::string share_dir;
};

// A query's own workspace (joint values, forward kinematics), so that concurrent queries into different frames
// stay thread-safe: a few hundred doubles, not an mjData (an env holds several frames).
struct QueryScratch {
  std::vector<double> joints, xpos, xquat;
};

// What a query fills. Sized by MotionLibrary::MakeFrame(); reused without allocation.
struct MotionFrame {
  double root_pos[3], root_quat[4];  // w-first
  double root_lin_vel_w[3], root_ang_vel_w[3];
  std::vector<double> joint_pos, joint_vel;  // (J)
  std::vector<double> body_pos_w;            // (B, 3)
  std::vector<double> point_pos_w;           // (K, 3)
  std::vector<double> foot_lowest_z;         // (F) m, world z of each foot's sole (lowest collision point)
  QueryScratch scratch;
};

// Which parts of a MotionFrame a query fills (the rest is left as it was): queries for future frames
// of the observation need far less than the full state.
enum MotionFields : unsigned {
  kRoot = 1,      // root pos, quat, lin/ang velocity
  kJoints = 2,    // joint positions
  kBodies = 4,    // body positions
  kPoints = 8,    // key-point positions and the feet's lowest points
  kJointVel = 16,  // joint velocities (derived from the neighbouring frames: asked only where read)
  kAllFields = 31,
};

class MotionLibrary {
 public:
  // Derives every clip (of the selected splits) of the datasets; each must be for `robot`.
  MotionLibrary(std::shared_ptr<const Robot> robot, const std::vector<MotionDataset>& datasets,
                const MotionLibraryOptions& options, const std::vector<std::string>& dataset_names = {});
  // Loads dataset files (one clip at a time) and builds the library, shared through options.share_dir if set.
  static std::shared_ptr<MotionLibrary> Load(std::shared_ptr<const Robot> robot, const std::vector<std::string>& paths,
                                             const MotionLibraryOptions& options);

  int num_clips() const { return static_cast<int>(clips_.size()); }
  const ClipInfo& info(int clip) const { return infos_[clip]; }
  const ClipKinematics& kinematics(int clip) const { return clips_[clip]; }
  double duration(int clip) const { return clips_[clip].duration(); }
  double fps() const { return options_.kinematics.fps; }
  const Robot& robot() const { return *robot_; }
  size_t bytes() const;
  int total_frames() const;
  // False when the clips were mapped from a file another process of the machine derived (share_dir).
  bool derived_here() const { return derived_here_; }

  MotionFrame MakeFrame() const;
  // The reference at time t (s, clamped to [0, duration]): linear interpolation between the two nearest
  // frames for positions and velocities, slerp for orientations; the body positions are the forward kinematics
  // of the interpolated pose. Thread-safe (const) for different frames.
  void Query(int clip, double t, MotionFrame* out, unsigned fields = kAllFields) const;
  // A batch of (clip, time) pairs.
  void QueryBatch(const int* clips, const double* times, int n, MotionFrame* out, unsigned fields = kAllFields) const;

  // ---- sampling (weight x difficulty) ----
  // Draws a clip index with probability proportional to weight x difficulty.
  int SampleClip(std::mt19937_64& rng) const;
  // A training episode's start time (s) in `clip` from one uniform draw u in [0, 1): in
  // [0, duration - start_margin_s], uniform or weighted by the segment sampler.
  double SampleStart(int clip, double u) const { return segments_.SampleStart(clip, u); }
  // Updates the clip's difficulty after an episode that covered `completed_fraction` of it, and its segments
  // after one that failed at `fail_time_s` (s from the clip's start; negative: it did not fail). Not
  // thread-safe: the env pool applies these in env order after each parallel step (determinism).
  void ReportEpisode(int clip, double completed_fraction, double fail_time_s = -1);
  const std::vector<double>& difficulty() const { return difficulty_; }
  void set_difficulty(const std::vector<double>& d);
  // Extra per-clip sampling multiplier (hard-negative mining); default 1.
  void set_sampling_boost(const std::vector<double>& boost);
  double SamplingProbability(int clip) const;
  // (Re)starts the segment sampler with these options (every clip's bins at no failures).
  void ConfigureSegments(const SegmentOptions& options);
  const SegmentSampler& segments() const { return segments_; }
  SegmentSampler& segments() { return segments_; }

 private:
  MotionLibrary(std::shared_ptr<const Robot> robot, const MotionLibraryOptions& options, LibraryClips clips);
  void Init();
  void RebuildCdf();
  std::shared_ptr<const Robot> robot_;
  BodyChain chain_;  // the reference's body positions (kBodies)
  MotionLibraryOptions options_;
  std::vector<ClipKinematics> clips_;
  std::vector<ClipInfo> infos_;
  std::vector<double> difficulty_, boost_, cdf_;
  SegmentSampler segments_;
  bool derived_here_ = true;
};

}  // namespace mimicpool
