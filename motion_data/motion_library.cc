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
    : robot_(std::move(robot)), options_(options) {
  for (size_t di = 0; di < datasets.size(); ++di) {
    const MotionDataset& ds = datasets[di];
    const std::string name = di < dataset_names.size() ? dataset_names[di] : "dataset " + std::to_string(di);
    CheckDatasetRobot(ds, robot_->config().name, robot_->config().joint_names, name);
    for (const MotionClip& c : ds.clips) {
      if (!options.splits.empty() &&
          std::find(options.splits.begin(), options.splits.end(), c.split) == options.splits.end())
        continue;
      clips_.push_back(DeriveKinematics(*robot_, c, options.kinematics));
      ClipInfo info;
      info.name = c.name;
      info.source = c.source;
      info.split = c.split;
      info.label = c.label;
      info.tags = c.tags;
      info.weight = c.weight;
      info.dataset = name;
      info.duration = clips_.back().duration();
      info.num_frames = clips_.back().num_frames;
      infos_.push_back(std::move(info));
    }
  }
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
  std::vector<MotionDataset> datasets;
  for (const auto& p : paths) datasets.push_back(ReadDataset(p));
  auto lib = std::make_shared<MotionLibrary>(std::move(robot), datasets, options, paths);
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
  f.body_quat_w.assign(4 * nb, 0);
  f.body_lin_vel_w.assign(3 * nb, 0);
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
  if (fields & kRoot) {
    Lerp(&k.root_pos[3 * i0], &k.root_pos[3 * i1], s, 3, out->root_pos);
    SlerpF(&k.root_quat[4 * i0], &k.root_quat[4 * i1], s, out->root_quat);
    Lerp(&k.root_lin_vel_w[3 * i0], &k.root_lin_vel_w[3 * i1], s, 3, out->root_lin_vel_w);
    Lerp(&k.root_ang_vel_w[3 * i0], &k.root_ang_vel_w[3 * i1], s, 3, out->root_ang_vel_w);
  }
  const int nj = k.num_joints;
  if (fields & kJoints) {
    Lerp(&k.joint_pos[nj * i0], &k.joint_pos[nj * i1], s, nj, out->joint_pos.data());
    Lerp(&k.joint_vel[nj * i0], &k.joint_vel[nj * i1], s, nj, out->joint_vel.data());
  }
  const int nb = k.num_bodies;
  if (fields & kBodies) {
    Lerp(&k.body_pos_w[3 * nb * i0], &k.body_pos_w[3 * nb * i1], s, 3 * nb, out->body_pos_w.data());
    Lerp(&k.body_lin_vel_w[3 * nb * i0], &k.body_lin_vel_w[3 * nb * i1], s, 3 * nb, out->body_lin_vel_w.data());
    for (int b = 0; b < nb; ++b)
      SlerpF(&k.body_quat_w[4 * (nb * i0 + b)], &k.body_quat_w[4 * (nb * i1 + b)], s, &out->body_quat_w[4 * b]);
  }
  const int np = k.num_points;
  if (fields & kPoints) {
    Lerp(&k.point_pos_w[3 * np * i0], &k.point_pos_w[3 * np * i1], s, 3 * np, out->point_pos_w.data());
    const int nf = static_cast<int>(out->foot_lowest_z.size());
    Lerp(&k.foot_lowest_z[nf * i0], &k.foot_lowest_z[nf * i1], s, nf, out->foot_lowest_z.data());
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
