#include "motion_data/motion_check.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <limits>
#include <map>
#include <set>

#include "envs/common/error.h"
#include "motion_data/motion_kinematics.h"

namespace mimicpool {
namespace {

// printf into a std::string: the messages mix names and numbers with fixed precision.
std::string Format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string Format(const char* fmt, ...) {
  char buf[512];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  return buf;
}

// Counts non-finite values of one array and remembers where the first one is (for the message).
void CountNonFinite(const std::vector<double>& values, int columns, const char* array, int* count,
                    std::string* first) {
  for (size_t i = 0; i < values.size(); ++i) {
    if (std::isfinite(values[i])) continue;
    if (first->empty())
      *first = Format("%s[%zu, %zu] = %g", array, i / columns, i % columns, values[i]);
    ++*count;
  }
}

// Seconds a clip spans, or 0 when its shape does not allow saying (broken fps or a single frame).
double ClipSeconds(const ClipCheck& c) {
  return (c.frames > 1 && std::isfinite(c.fps) && c.fps > 0) ? (c.frames - 1) / c.fps : 0.0;
}

const char* Status(const ClipCheck& c) {
  if (c.broken) return "BROKEN";
  return c.warnings.empty() ? "OK" : "WARN";
}

// The clip name cut to the table's column, marked so that a cut name is not mistaken for another clip.
std::string Truncate(const std::string& name, size_t width) {
  if (name.size() <= width) return name;
  return name.substr(0, width - 3) + "...";
}

// The arrays' shapes: every later check indexes them by frame. False when the clip is broken.
bool CheckShape(const MotionClip& clip, int nj, ClipCheck* c) {
  try {
    ValidateClipShape(clip, nj, "motion check");
  } catch (const Error& e) {
    c->broken = true;
    c->errors.push_back(e.what());
    return false;
  }
  return true;
}

// NaN or inf anywhere, fps included. False when there is any (the clip is broken).
bool CheckFiniteValues(const MotionClip& clip, int nj, ClipCheck* c) {
  std::string first_bad;
  CountNonFinite(clip.root_pos, 3, "root_pos", &c->non_finite, &first_bad);
  CountNonFinite(clip.root_quat, 4, "root_quat", &c->non_finite, &first_bad);
  CountNonFinite(clip.joint_pos, nj, "joint_pos", &c->non_finite, &first_bad);
  if (!std::isfinite(clip.fps)) {
    if (first_bad.empty()) first_bad = Format("fps = %g", clip.fps);
    ++c->non_finite;
  }
  if (c->non_finite > 0) {
    c->broken = true;
    c->errors.push_back(Format("non-finite values (NaN or inf): %d, first %s", c->non_finite, first_bad.c_str()));
    return false;
  }
  return true;
}

// Root quaternions: a non-unit one is a sloppy export (warning); one of norm ~0 has no orientation at
// all, so the pose of that frame is undefined (broken). Normalises those of *pose; false when broken.
bool NormaliseRootQuats(const CheckThresholds& t, MotionClip* pose, ClipCheck* c) {
  const int n = c->frames;
  int zero_quat_frames = 0;
  double min_norm = std::numeric_limits<double>::infinity(), max_norm = 0;
  for (int f = 0; f < n; ++f) {
    double* q = pose->root_quat.data() + 4 * f;
    const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (std::abs(norm - 1) <= t.quat_norm_tolerance) continue;
    ++c->bad_quat_frames;
    min_norm = std::min(min_norm, norm);
    max_norm = std::max(max_norm, norm);
    if (norm < 1e-9) {
      ++zero_quat_frames;
      continue;
    }
    for (int k = 0; k < 4; ++k) q[k] /= norm;
  }
  if (zero_quat_frames > 0) {
    c->broken = true;
    c->errors.push_back(Format("root quaternion of zero norm in %d frames", zero_quat_frames));
    return false;
  }
  if (c->bad_quat_frames > 0)
    c->warnings.push_back(Format("non-unit root quaternion: %d frames, norm %.4f to %.4f (normalised for the checks)",
                                 c->bad_quat_frames, min_norm, max_norm));
  return true;
}

// Joint limits per (frame, joint).
void CheckJointLimits(const Robot& robot, const MotionClip& clip, int nj, const CheckThresholds& t, ClipCheck* c) {
  const int n = c->frames;
  int worst_joint = -1, worst_frame = -1;
  for (int f = 0; f < n; ++f)
    for (int j = 0; j < nj; ++j) {
      const double q = clip.joint_pos[static_cast<size_t>(nj) * f + j];
      const double excess = std::max(robot.range_low()[j] - q, q - robot.range_high()[j]);
      if (excess <= t.joint_limit_margin) continue;
      ++c->limit_violations;
      if (excess > c->max_limit_excess) {
        c->max_limit_excess = excess;
        worst_joint = j;
        worst_frame = f;
      }
    }
  if (worst_joint >= 0) {
    c->worst_limit_joint = robot.config().joint_names[worst_joint];
    c->warnings.push_back(Format("joint limits exceeded: %d (frame, joint) pairs, worst %.3f rad beyond the range of "
                                 "%s (frame %d)",
                                 c->limit_violations, c->max_limit_excess, c->worst_limit_joint.c_str(), worst_frame));
  }
}

// Forward kinematics per frame of the (normalised) pose: the feet against the floor (z = 0) and the stance
// phases per foot.
void CheckFeet(const Robot& robot, const MotionClip& pose, const CheckThresholds& t, ClipCheck* c) {
  const int n = c->frames;
  const mjModel* m = robot.model();
  DataPtr data = MakeData(m);
  mjData* d = data.get();
  const std::vector<int>& feet = robot.feet();
  const size_t nfeet = feet.size();
  std::vector<bool> in_stance(nfeet, false);
  std::vector<double> phase_slide(nfeet, 0.0), prev_x(nfeet), prev_y(nfeet);
  int slide_foot = -1;
  double foot_sum = 0;
  c->foot_min = std::numeric_limits<double>::infinity();
  c->foot_max = -std::numeric_limits<double>::infinity();
  for (int f = 0; f < n; ++f) {
    SetClipPose(robot, pose, f, d);
    mj_kinematics(m, d);
    const double z = robot.LowestFootZ(d);
    c->foot_min = std::min(c->foot_min, z);
    c->foot_max = std::max(c->foot_max, z);
    foot_sum += z;
    if (z < t.penetration) ++c->below_floor_frames;
    for (size_t k = 0; k < nfeet; ++k) {
      const double foot_z = robot.FootLowestZ(d, static_cast<int>(k));
      const double x = d->xpos[3 * feet[k]], y = d->xpos[3 * feet[k] + 1];
      if (foot_z < t.stance_height) {
        // Travel accumulates only between consecutive stance frames: a lift ends the phase.
        if (in_stance[k]) phase_slide[k] += std::hypot(x - prev_x[k], y - prev_y[k]);
        else phase_slide[k] = 0;
        in_stance[k] = true;
        if (phase_slide[k] > c->max_slide) {
          c->max_slide = phase_slide[k];
          slide_foot = static_cast<int>(k);
        }
      } else {
        in_stance[k] = false;
      }
      prev_x[k] = x;
      prev_y[k] = y;
    }
  }
  c->foot_mean = foot_sum / n;
  if (c->below_floor_frames > 0)
    c->warnings.push_back(Format("feet below the floor: %d frames, lowest %.3f m", c->below_floor_frames, c->foot_min));
  if (c->foot_min > t.floating)
    c->warnings.push_back(Format("floating: the feet never touch the floor, lowest foot point %.3f m (above %.3f m in "
                                 "every frame)",
                                 c->foot_min, t.floating));
  if (c->max_slide > t.slide)
    c->warnings.push_back(Format("foot sliding in stance: %.3f m of horizontal travel of %s within one stance phase",
                                 c->max_slide, mj_id2name(m, mjOBJ_BODY, feet[slide_foot])));
}

// Root and joint speeds between consecutive frames.
void CheckSpeeds(const Robot& robot, const MotionClip& clip, int nj, const CheckThresholds& t, ClipCheck* c) {
  const int n = c->frames;
  int fastest_root_frame = 0, fastest_joint = -1;
  for (int f = 1; f < n; ++f) {
    const double* p0 = clip.root_pos.data() + 3 * (f - 1);
    const double* p1 = p0 + 3;
    const double v = std::sqrt((p1[0] - p0[0]) * (p1[0] - p0[0]) + (p1[1] - p0[1]) * (p1[1] - p0[1]) +
                               (p1[2] - p0[2]) * (p1[2] - p0[2])) *
                     clip.fps;
    if (v > t.root_speed) ++c->root_speed_outliers;
    if (v > c->max_root_speed) {
      c->max_root_speed = v;
      fastest_root_frame = f;
    }
    const double* q0 = clip.joint_pos.data() + static_cast<size_t>(nj) * (f - 1);
    const double* q1 = q0 + nj;
    for (int j = 0; j < nj; ++j) {
      const double w = std::abs(q1[j] - q0[j]) * clip.fps;
      if (w > t.joint_speed) ++c->joint_speed_outliers;
      if (w > c->max_joint_speed) {
        c->max_joint_speed = w;
        fastest_joint = j;
      }
    }
  }
  if (fastest_joint >= 0) c->fastest_joint = robot.config().joint_names[fastest_joint];
  if (c->root_speed_outliers > 0)
    c->warnings.push_back(Format("teleport or root speed outlier: %d frame pairs above %.1f m/s, max %.2f m/s "
                                 "(frames %d-%d)",
                                 c->root_speed_outliers, t.root_speed, c->max_root_speed, fastest_root_frame - 1,
                                 fastest_root_frame));
  if (c->joint_speed_outliers > 0)
    c->warnings.push_back(Format("joint speed outlier: %d (frame pair, joint) above %.1f rad/s, max %.1f rad/s (%s)",
                                 c->joint_speed_outliers, t.joint_speed, c->max_joint_speed, c->fastest_joint.c_str()));
}

}  // namespace

ClipCheck CheckClip(const Robot& robot, const MotionClip& clip, const CheckThresholds& t) {
  ClipCheck c;
  c.name = clip.name;
  c.frames = clip.num_frames();
  c.fps = clip.fps;
  const int nj = robot.num_joints();
  if (!CheckShape(clip, nj, &c) || !CheckFiniteValues(clip, nj, &c)) return c;
  // The kinematics runs on a copy with normalised root quaternions.
  MotionClip pose = clip;
  if (!NormaliseRootQuats(t, &pose, &c)) return c;
  CheckJointLimits(robot, clip, nj, t, &c);
  CheckFeet(robot, pose, t, &c);
  CheckSpeeds(robot, clip, nj, t, &c);
  return c;
}

DatasetCheck CheckDataset(const Robot& robot, const MotionDataset& dataset, const CheckThresholds& thresholds) {
  DatasetCheck check;
  check.clips.reserve(dataset.clips.size());
  for (const MotionClip& clip : dataset.clips) {
    ClipCheck c = CheckClip(robot, clip, thresholds);
    if (c.broken) ++check.broken;
    else if (!c.warnings.empty()) ++check.warned;
    check.total_frames += c.frames;
    check.total_seconds += ClipSeconds(c);
    check.clips.push_back(std::move(c));
  }
  return check;
}

std::string WarningShares(const std::vector<ClipCheck>& clips) {
  std::map<std::string, int> clips_with;  // kind -> clips
  for (const ClipCheck& c : clips) {
    std::set<std::string> kinds;
    for (const std::string& w : c.warnings) kinds.insert(w.substr(0, w.find(':')));
    for (const std::string& k : kinds) ++clips_with[k];
  }
  std::vector<std::pair<int, std::string>> order;
  for (const auto& [kind, n] : clips_with) order.push_back({-n, kind});
  std::sort(order.begin(), order.end());
  std::string s;
  for (const auto& [n, kind] : order)
    s += Format("  %s: %d of %zu clips (%.1f%%)\n", kind.c_str(), -n, clips.size(), 100.0 * -n / clips.size());
  return s;
}

void PrintCheckReport(const DatasetCheck& check, std::FILE* out) {
  constexpr int kNameWidth = 28;
  std::fprintf(out, "%-*s %7s %8s %-6s %5s %5s %6s %7s %8s %8s %8s %7s %7s %6s\n", kNameWidth, "clip", "frames",
               "seconds", "status", "nan", "badq", "limit", "limit", "foot_min", "foot_avg", "foot_max", "root_v",
               "joint_v", "slide");
  std::fprintf(out, "%-*s %7s %8s %-6s %5s %5s %6s %7s %8s %8s %8s %7s %7s %6s\n", kNameWidth, "", "", "(s)", "",
               "", "", "(n)", "(rad)", "(mm)", "(mm)", "(mm)", "(m/s)", "(rad/s)", "(mm)");
  for (const ClipCheck& c : check.clips) {
    std::fprintf(out, "%-*s %7d %8.2f %-6s %5d %5d", kNameWidth, Truncate(c.name, kNameWidth).c_str(), c.frames,
                 ClipSeconds(c), Status(c), c.non_finite, c.bad_quat_frames);
    if (c.broken) {
      // The per-frame checks did not run: no numbers to show.
      std::fprintf(out, " %6s %7s %8s %8s %8s %7s %7s %6s\n", "-", "-", "-", "-", "-", "-", "-", "-");
      continue;
    }
    std::fprintf(out, " %6d %7.3f %8.1f %8.1f %8.1f %7.2f %7.1f %6.1f\n", c.limit_violations, c.max_limit_excess,
                 1000 * c.foot_min, 1000 * c.foot_mean, 1000 * c.foot_max, c.max_root_speed, c.max_joint_speed,
                 1000 * c.max_slide);
  }
  const int hours = static_cast<int>(check.total_seconds / 3600);
  std::fprintf(out, "total: %zu clips, %d frames, %d h %.1f min, %d broken, %d warned\n", check.clips.size(),
               check.total_frames, hours, (check.total_seconds - 3600.0 * hours) / 60, check.broken, check.warned);
  const std::string shares = WarningShares(check.clips);
  if (!shares.empty()) std::fprintf(out, "clips with each warning:\n%s", shares.c_str());
  for (const ClipCheck& c : check.clips) {
    if (c.errors.empty() && c.warnings.empty()) continue;
    std::fprintf(out, "%s (%s):\n", c.name.c_str(), Status(c));
    for (const std::string& e : c.errors) std::fprintf(out, "    error: %s\n", e.c_str());
    for (const std::string& w : c.warnings) std::fprintf(out, "    warning: %s\n", w.c_str());
  }
}

}  // namespace mimicpool
