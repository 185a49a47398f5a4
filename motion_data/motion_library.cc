#include "motion_data/motion_library.h"

#include <algorithm>
#include <cmath>

#include "envs/common/error.h"
#include "envs/common/random.h"
#include "envs/mujoco/quat.h"
#include "motion_data/motion_dataset.h"

namespace mimicpool {
namespace {

// out[k] = (1 - s) a[k] + s b[k] for float inputs.
inline void Lerp(const float* a, const float* b, double s, int n, double* out) {
  for (int k = 0; k < n; ++k) out[k] = (1 - s) * a[k] + s * b[k];
}

inline void SlerpF(const float* a, const float* b, double s, double* out) {
  const double qa[4] = {a[0], a[1], a[2], a[3]}, qb[4] = {b[0], b[1], b[2], b[3]};
  quat::Slerp(qa, qb, s, out);
}

}  // namespace

MotionLibrary::MotionLibrary(std::shared_ptr<const Robot> robot, const std::vector<MotionDataset>& datasets,
                             const MotionLibraryOptions& options, const std::vector<std::string>& dataset_names)
    : robot_(std::move(robot)), chain_(*robot_), options_(options) {
  for (size_t di = 0; di < datasets.size(); ++di) {
    const MotionDataset& ds = datasets[di];
    const std::string name = di < dataset_names.size() ? dataset_names[di] : "dataset " + std::to_string(di);
    CheckDatasetRobot(ds, robot_->config().name, robot_->config().joint_names, name);
    for (const MotionClip& c : ds.clips) {
      if (!options.splits.empty() &&
          std::find(options.splits.begin(), options.splits.end(), c.split) == options.splits.end())
        continue;
      clips_.push_back(DeriveKinematics(*robot_, c, options.kinematics));
      infos_.push_back(ClipInfo::Of(c, name));
      infos_.back().Complete(clips_.back());
    }
  }
  Init();
}

MotionLibrary::MotionLibrary(std::shared_ptr<const Robot> robot, const MotionLibraryOptions& options, LibraryClips clips)
    : robot_(std::move(robot)), chain_(*robot_), options_(options), clips_(std::move(clips.clips)), infos_(std::move(clips.infos)),
      derived_here_(clips.derived) {
  Init();
}

void MotionLibrary::Init() {
  difficulty_.assign(clips_.size(), options_.difficulty_init);
  boost_.assign(clips_.size(), 1.0);
  RebuildCdf();
  ConfigureSegments(options_.segments);
}

void MotionLibrary::ConfigureSegments(const SegmentOptions& options) {
  options_.segments = options;
  std::vector<double> max_start(clips_.size());
  for (size_t c = 0; c < clips_.size(); ++c)
    max_start[c] = std::max(0.0, clips_[c].duration() - options_.start_margin_s);
  segments_ = SegmentSampler(max_start, options);
}

std::shared_ptr<MotionLibrary> MotionLibrary::Load(std::shared_ptr<const Robot> robot,
                                                   const std::vector<std::string>& paths,
                                                   const MotionLibraryOptions& options) {
  LibraryClips clips =
      LoadLibraryClips(*robot, paths, options.kinematics, options.splits, options.share_dir);
  std::shared_ptr<MotionLibrary> lib(new MotionLibrary(std::move(robot), options, std::move(clips)));
  if (lib->num_clips() == 0) {
    std::string splits;
    for (const auto& s : options.splits) splits += (splits.empty() ? "" : ", ") + s;
    throw Error((paths.empty() ? std::string("motion library") : paths[0]) + ": no clips" +
                (splits.empty() ? "" : " in split(s) " + splits));
  }
  return lib;
}

size_t MotionLibrary::bytes() const {
  size_t b = 0;
  for (const auto& c : clips_) b += c.bytes();
  return b;
}

int MotionLibrary::total_frames() const {
  int n = 0;
  for (const auto& c : clips_) n += c.num_frames;
  return n;
}

MotionFrame MotionLibrary::MakeFrame() const {
  MotionFrame f;
  const int nj = robot_->num_joints(), nb = robot_->model()->nbody - 1;
  const int np = static_cast<int>(robot_->key_points().size());
  f.joint_pos.assign(nj, 0);
  f.joint_vel.assign(nj, 0);
  f.body_pos_w.assign(3 * nb, 0);
  f.point_pos_w.assign(3 * np, 0);
  f.foot_lowest_z.assign(robot_->feet().size(), 0);
  return f;
}

void MotionLibrary::Query(int clip, double t, MotionFrame* out, unsigned fields) const {
  const ClipKinematics& k = clips_[clip];
  const double x = std::clamp(t * k.fps, 0.0, k.num_frames - 1.0);
  const int i0 = std::min(static_cast<int>(x), k.num_frames - 1);
  const int i1 = std::min(i0 + 1, k.num_frames - 1);
  const double s = x - i0;
  double root_pos[3], root_quat[4];
  Lerp(&k.root_pos[3 * i0], &k.root_pos[3 * i1], s, 3, root_pos);
  if (fields & (kRoot | kBodies)) SlerpF(&k.root_quat[4 * i0], &k.root_quat[4 * i1], s, root_quat);
  if (fields & kRoot) {
    std::copy(root_pos, root_pos + 3, out->root_pos);
    std::copy(root_quat, root_quat + 4, out->root_quat);
    Lerp(&k.root_lin_vel_w[3 * i0], &k.root_lin_vel_w[3 * i1], s, 3, out->root_lin_vel_w);
    Lerp(&k.root_ang_vel_w[3 * i0], &k.root_ang_vel_w[3 * i1], s, 3, out->root_ang_vel_w);
  }
  const int nj = k.num_joints;
  std::vector<double>& q = out->scratch.joints;
  q.resize(2 * static_cast<size_t>(nj));
  if (fields & (kJoints | kBodies)) {
    k.joint_pos.Interpolate(i0, i1, s, q.data());
  }
  if (fields & kJoints) std::copy(q.begin(), q.begin() + nj, out->joint_pos.begin());
  if (fields & kJointVel) {
    k.JointVelocity(i0, out->joint_vel.data());
    if (s > 0) {
      k.JointVelocity(i1, q.data() + nj);
      for (int j = 0; j < nj; ++j) out->joint_vel[j] = (1 - s) * out->joint_vel[j] + s * q[nj + j];
    }
  }
  if (fields & kBodies) {
    chain_.Positions(root_pos, root_quat, q.data(), &out->scratch.xpos, &out->scratch.xquat);
    std::copy(out->scratch.xpos.begin() + 3, out->scratch.xpos.end(), out->body_pos_w.begin());
  }
  if (fields & kPoints) {
    k.point_rel.Interpolate(i0, i1, s, out->point_pos_w.data());
    for (int p = 0; p < k.num_points; ++p)
      for (int c = 0; c < 3; ++c) out->point_pos_w[3 * p + c] += root_pos[c];
    k.foot_lowest_z.Interpolate(i0, i1, s, out->foot_lowest_z.data());
  }
}

void MotionLibrary::QueryBatch(const int* clips, const double* times, int n, MotionFrame* out, unsigned fields) const {
  for (int i = 0; i < n; ++i) Query(clips[i], times[i], &out[i], fields);
}

void MotionLibrary::RebuildCdf() {
  cdf_.resize(clips_.size());
  double total = 0;
  for (size_t c = 0; c < clips_.size(); ++c) {
    total += infos_[c].weight * difficulty_[c] * boost_[c];
    cdf_[c] = total;
  }
}

int MotionLibrary::SampleClip(std::mt19937_64& rng) const {
  if (cdf_.empty()) throw Error("motion library is empty");
  const double total = cdf_.back();
  if (!(total > 0)) return static_cast<int>(Uniform01(rng) * cdf_.size());  // all weights zero: uniform
  const double u = Uniform01(rng) * total;
  const auto it = std::upper_bound(cdf_.begin(), cdf_.end(), u);
  return std::min(static_cast<int>(it - cdf_.begin()), num_clips() - 1);
}

void MotionLibrary::ReportEpisode(int clip, double completed_fraction, double fail_time_s) {
  segments_.Report(clip, fail_time_s);
  double& d = difficulty_[clip];
  if (completed_fraction <= options_.fail_fraction)
    d *= options_.difficulty_up;
  else if (completed_fraction >= options_.success_fraction)
    d *= options_.difficulty_down;
  d = std::clamp(d, options_.difficulty_min, options_.difficulty_max);
  RebuildCdf();
}

void MotionLibrary::set_difficulty(const std::vector<double>& d) {
  if (d.size() != difficulty_.size())
    throw Error("motion library: difficulty state has " + std::to_string(d.size()) + " clips, library has " +
                std::to_string(difficulty_.size()));
  difficulty_ = d;
  RebuildCdf();
}

void MotionLibrary::set_sampling_boost(const std::vector<double>& boost) {
  if (boost.size() != boost_.size()) throw Error("motion library: sampling boost size mismatch");
  boost_ = boost;
  RebuildCdf();
}

double MotionLibrary::SamplingProbability(int clip) const {
  const double total = cdf_.back();
  return (cdf_[clip] - (clip ? cdf_[clip - 1] : 0.0)) / total;
}

}  // namespace mimicpool
