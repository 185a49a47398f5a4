#include "trainer/deploy/reference_guard.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace mimicpool {
namespace {

template <typename... Args>
std::string Format(const char* fmt, Args... args) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

}  // namespace

std::string CheckReference(const ReferenceFrame& f, const ReferenceFrame* last, double dt_s,
                           const ReferenceLimits& l) {
  if (f.root_height < l.root_height_min || f.root_height > l.root_height_max)
    return Format("root height %.3f m is outside [%.2f, %.2f] m", f.root_height, l.root_height_min,
                  l.root_height_max);
  for (int i = 0; i < 2; ++i)
    if (std::abs(f.rpy[i]) > l.max_tilt)
      return Format("%s %.3f rad exceeds +-%.2f rad", i == 0 ? "roll" : "pitch", f.rpy[i], l.max_tilt);
  for (int i = 0; i < 3; ++i)
    if (std::abs(f.lin_vel_b[i]) > l.max_lin_vel)
      return Format("root velocity %c %.3f m/s exceeds +-%.2f m/s", "xyz"[i], f.lin_vel_b[i], l.max_lin_vel);
  if (std::abs(f.yaw_rate_b) > l.max_yaw_rate)
    return Format("yaw rate %.3f rad/s exceeds +-%.2f rad/s", f.yaw_rate_b, l.max_yaw_rate);
  const size_t nj = std::min({f.q.size(), l.q_low.size(), l.q_high.size(), l.joint_names.size()});
  for (size_t j = 0; j < nj; ++j)
    if (f.q[j] < l.q_low[j] - l.joint_margin || f.q[j] > l.q_high[j] + l.joint_margin)
      return Format("joint %s %.3f rad is outside its range [%.3f, %.3f] rad (+-%.2f rad margin)",
                    l.joint_names[j].c_str(), f.q[j], l.q_low[j], l.q_high[j], l.joint_margin);
  if (!last || last->q.size() != f.q.size()) return "";
  const double dt = std::max(dt_s, 1e-6);
  if (l.max_height_speed > 0 && std::abs(f.root_height - last->root_height) > l.max_height_speed * dt)
    return Format("root height jumps %.3f m in %.3f s (more than %.2f m/s)", f.root_height - last->root_height, dt,
                  l.max_height_speed);
  if (l.max_joint_speed > 0)
    for (size_t j = 0; j < nj; ++j)
      if (std::abs(f.q[j] - last->q[j]) > l.max_joint_speed * dt)
        return Format("joint %s jumps %.3f rad in %.3f s (more than %.1f rad/s)", l.joint_names[j].c_str(),
                      f.q[j] - last->q[j], dt, l.max_joint_speed);
  return "";
}

int LimitTargetStep(const std::vector<double>& previous, double max_step, std::vector<double>* targets) {
  if (!(max_step > 0) || previous.size() != targets->size()) return 0;
  int held = 0;
  for (size_t j = 0; j < targets->size(); ++j) {
    const double t = std::clamp((*targets)[j], previous[j] - max_step, previous[j] + max_step);
    if (t != (*targets)[j]) ++held;
    (*targets)[j] = t;
  }
  return held;
}

}  // namespace mimicpool
