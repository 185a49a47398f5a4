#include "trainer/deploy/twist_mimic.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>

#include "envs/common/error.h"

namespace mimicpool {

const char* const kTwistMimicJointNames[kTwistMimicJoints] = {
    "left_hip_pitch_joint",      "left_hip_roll_joint",      "left_hip_yaw_joint",
    "left_knee_joint",           "left_ankle_pitch_joint",   "left_ankle_roll_joint",
    "right_hip_pitch_joint",     "right_hip_roll_joint",     "right_hip_yaw_joint",
    "right_knee_joint",          "right_ankle_pitch_joint",  "right_ankle_roll_joint",
    "waist_yaw_joint",           "waist_roll_joint",         "waist_pitch_joint",
    "left_shoulder_pitch_joint", "left_shoulder_roll_joint", "left_shoulder_yaw_joint",
    "left_elbow_joint",          "left_wrist_roll_joint",    "right_shoulder_pitch_joint",
    "right_shoulder_roll_joint", "right_shoulder_yaw_joint", "right_elbow_joint",
    "right_wrist_roll_joint"};

std::vector<double> ParseMimicJson(const std::string& text, const std::string& source) {
  // A hand-written reader of one flat array: bounded work per byte, no recursion, no allocation beyond the
  // values (the stream is untrusted and read 50 times a second).
  constexpr size_t kMaxValues = 1024;
  const char* p = text.data();
  const char* end = p + text.size();
  const auto skip = [&] {
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r')) ++p;
  };
  const auto where = [&] { return source + ": at byte " + std::to_string(p - text.data()); };
  skip();
  if (p == end || *p != '[') throw Error(source + ": expected a JSON array of numbers '[...]'");
  ++p;
  std::vector<double> values;
  skip();
  if (p < end && *p == ']') {
    ++p;
  } else {
    for (;;) {
      skip();
      for (const char* word : {"NaN", "Infinity", "-Infinity", "nan", "inf", "-inf"})
        if (static_cast<size_t>(end - p) >= std::strlen(word) && std::strncmp(p, word, std::strlen(word)) == 0)
          throw Error(where() + ": value " + std::to_string(values.size()) + " is " + word +
                      " (every value must be a finite number)");
      double v = 0;
      const auto [next, ec] = std::from_chars(p, end, v);
      if (ec == std::errc::result_out_of_range)
        throw Error(where() + ": value " + std::to_string(values.size()) + " is out of range");
      if (ec != std::errc() || next == p)
        throw Error(where() + ": expected a number (value " + std::to_string(values.size()) + ")");
      if (!std::isfinite(v)) throw Error(where() + ": value " + std::to_string(values.size()) + " is not finite");
      if (values.size() == kMaxValues) throw Error(source + ": more than 1024 values");
      values.push_back(v);
      p = next;
      skip();
      if (p < end && *p == ',') {
        ++p;
        continue;
      }
      if (p < end && *p == ']') {
        ++p;
        break;
      }
      throw Error(where() + ": expected ',' or ']' after value " + std::to_string(values.size() - 1));
    }
  }
  skip();
  if (p != end) throw Error(where() + ": unexpected text after the array");
  return values;
}

MimicCodec::MimicCodec(const std::vector<std::string>& joint_names, const std::vector<double>& default_pose)
    : default_pose_(default_pose) {
  for (const char* name : kTwistMimicJointNames) {
    const auto it = std::find(joint_names.begin(), joint_names.end(), name);
    if (it == joint_names.end())
      throw Error(std::string("the policy has no joint '") + name +
                  "', which TWIST's reference stream sends: it is not a G1 29-DoF policy");
    twist_to_policy_.push_back(static_cast<int>(it - joint_names.begin()));
  }
}

void MimicCodec::ToFrame(const std::vector<double>& v, const std::string& source, ReferenceFrame* f) const {
  const int n = static_cast<int>(v.size());
  if (n != kMimicRootDim + kTwistMimicJoints && n != full_size())
    throw Error(source + ": " + std::to_string(n) + " values, expected " +
                std::to_string(kMimicRootDim + kTwistMimicJoints) + " (TWIST's action_mimic_g1) or " +
                std::to_string(full_size()) + " (8 root values + every joint of the policy)");
  f->root_height = v[0];
  for (int i = 0; i < 3; ++i) f->rpy[i] = v[1 + i];
  for (int i = 0; i < 3; ++i) f->lin_vel_b[i] = v[4 + i];
  f->yaw_rate = v[7];
  if (n == full_size()) {
    f->q.assign(v.begin() + kMimicRootDim, v.end());
    return;
  }
  f->q = default_pose_;
  for (int k = 0; k < kTwistMimicJoints; ++k) f->q[twist_to_policy_[k]] = v[kMimicRootDim + k];
}

std::vector<double> MimicCodec::FromFrame(const ReferenceFrame& f, bool all_joints) const {
  std::vector<double> v = {f.root_height,  f.rpy[0],       f.rpy[1],       f.rpy[2],
                           f.lin_vel_b[0], f.lin_vel_b[1], f.lin_vel_b[2], f.yaw_rate};
  if (all_joints) {
    v.insert(v.end(), f.q.begin(), f.q.end());
  } else {
    for (int k = 0; k < kTwistMimicJoints; ++k) v.push_back(f.q[twist_to_policy_[k]]);
  }
  return v;
}

std::string JsonArray(const double* v, size_t n) {
  std::string s = "[";
  char buf[32];
  for (size_t i = 0; i < n; ++i) {
    const double x = std::isfinite(v[i]) ? v[i] : 0.0;  // JSON has no NaN; callers check before publishing
    const auto r = std::to_chars(buf, buf + sizeof buf, x);
    if (i) s += ',';
    s.append(buf, r.ptr);
  }
  return s + "]";
}

}  // namespace mimicpool
