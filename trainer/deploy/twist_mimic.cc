#include "trainer/deploy/twist_mimic.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>

#include "envs/common/error.h"

namespace mimicpool {

const char* const kG1BodyJointNames[kG1BodyJoints] = {
    "left_hip_pitch_joint",       "left_hip_roll_joint",       "left_hip_yaw_joint",
    "left_knee_joint",            "left_ankle_pitch_joint",    "left_ankle_roll_joint",
    "right_hip_pitch_joint",      "right_hip_roll_joint",      "right_hip_yaw_joint",
    "right_knee_joint",           "right_ankle_pitch_joint",   "right_ankle_roll_joint",
    "waist_yaw_joint",            "waist_roll_joint",          "waist_pitch_joint",
    "left_shoulder_pitch_joint",  "left_shoulder_roll_joint",  "left_shoulder_yaw_joint",
    "left_elbow_joint",           "left_wrist_roll_joint",     "left_wrist_pitch_joint",
    "left_wrist_yaw_joint",       "right_shoulder_pitch_joint", "right_shoulder_roll_joint",
    "right_shoulder_yaw_joint",   "right_elbow_joint",         "right_wrist_roll_joint",
    "right_wrist_pitch_joint",    "right_wrist_yaw_joint"};

const std::vector<std::string>& TwistMimicJointNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const char* n : kG1BodyJointNames)
      if (!std::strstr(n, "wrist_pitch") && !std::strstr(n, "wrist_yaw")) v.push_back(n);
    return v;
  }();
  return names;
}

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

MimicForm ParseMimicForm(const std::string& name, const std::string& source) {
  for (MimicForm f : {MimicForm::kTwist, MimicForm::kTwistNoWristRoll, MimicForm::kTwist2, MimicForm::kFull})
    if (name == MimicFormName(f)) return f;
  throw Error(source + ": '" + name + "' is not a stream form (expected twist, twist-no-wrist-roll, twist2 or full)");
}

const char* MimicFormName(MimicForm form) {
  switch (form) {
    case MimicForm::kTwist:
      return "twist";
    case MimicForm::kTwistNoWristRoll:
      return "twist-no-wrist-roll";
    case MimicForm::kTwist2:
      return "twist2";
    case MimicForm::kFull:
      return "full";
  }
  return "?";
}

namespace {

bool IsWristRoll(int twist_joint) { return twist_joint == 19 || twist_joint == 24; }

int IndexOf(const std::vector<std::string>& names, const char* name) {
  const auto it = std::find(names.begin(), names.end(), name);
  return it == names.end() ? -1 : static_cast<int>(it - names.begin());
}

}  // namespace

MimicCodec::MimicCodec(const std::vector<std::string>& joint_names, const std::vector<double>& default_pose)
    : default_pose_(default_pose) {
  for (const std::string& name : TwistMimicJointNames()) {
    const int i = IndexOf(joint_names, name.c_str());
    if (i < 0)
      throw Error("the policy has no joint '" + name +
                  "', which TWIST's reference stream sends: it is not a G1 29-DoF policy");
    twist_to_policy_.push_back(i);
  }
  // A policy of 25 or 23 joints would send its full form with as many values as TWIST's: told apart by count,
  // it would be read in TWIST's order.
  if (Size(MimicForm::kFull) == Size(MimicForm::kTwist) || Size(MimicForm::kFull) == Size(MimicForm::kTwistNoWristRoll))
    throw Error("the policy's " + std::to_string(joint_names.size()) +
                " joints give its full reference form as many values as one of TWIST's: not a G1 29-DoF policy");
  for (const char* name : kG1BodyJointNames) g1_to_policy_.push_back(IndexOf(joint_names, name));
  if (std::find(g1_to_policy_.begin(), g1_to_policy_.end(), -1) != g1_to_policy_.end()) g1_to_policy_.clear();
}

int MimicCodec::Size(MimicForm form) const {
  switch (form) {
    case MimicForm::kTwist:
      return kMimicRootDim + kTwistMimicJoints;
    case MimicForm::kTwistNoWristRoll:
      return kMimicRootDim + kTwistMimicJoints - 2;
    case MimicForm::kTwist2:
      return 6 + kG1BodyJoints;
    case MimicForm::kFull:
      return kMimicRootDim + static_cast<int>(default_pose_.size());
  }
  return 0;
}

MimicForm MimicCodec::ToFrame(const std::vector<double>& v, bool twist2, const std::string& source,
                              ReferenceFrame* f) const {
  const int n = static_cast<int>(v.size());
  if (twist2) {
    if (n != Size(MimicForm::kTwist2))
      throw Error(source + ": " + std::to_string(n) + " values, expected " +
                  std::to_string(Size(MimicForm::kTwist2)) +
                  " (TWIST2's body stream: vx, vy, root z, roll, pitch, yaw rate, 29 joints)");
    if (g1_to_policy_.empty())
      throw Error(source + ": TWIST2's body stream sends the G1's 29 joints, and the policy lacks some of them");
    f->lin_vel_b[0] = v[0];
    f->lin_vel_b[1] = v[1];
    f->lin_vel_b[2] = 0;
    f->root_height = v[2];
    f->rpy[0] = v[3];
    f->rpy[1] = v[4];
    f->yaw_rate_b = v[5];
    f->yaw_rate_w = std::cos(v[3]) * std::cos(v[4]) * v[5];
    f->q = default_pose_;
    for (int k = 0; k < kG1BodyJoints; ++k) f->q[g1_to_policy_[k]] = v[6 + k];
    return MimicForm::kTwist2;
  }
  MimicForm form;
  if (n == Size(MimicForm::kTwist))
    form = MimicForm::kTwist;
  else if (n == Size(MimicForm::kTwistNoWristRoll))
    form = MimicForm::kTwistNoWristRoll;
  else if (n == Size(MimicForm::kFull))
    form = MimicForm::kFull;
  else
    throw Error(source + ": " + std::to_string(n) + " values, expected " + std::to_string(Size(MimicForm::kTwist)) +
                " (TWIST's action_mimic_g1), " + std::to_string(Size(MimicForm::kTwistNoWristRoll)) +
                " (TWIST's g1_without_wrist_roll) or " + std::to_string(Size(MimicForm::kFull)) +
                " (8 root values + every joint of the policy)");
  f->root_height = v[0];
  for (int i = 0; i < 3; ++i) f->rpy[i] = v[1 + i];
  for (int i = 0; i < 3; ++i) f->lin_vel_b[i] = v[4 + i];
  f->yaw_rate_b = v[7];
  f->yaw_rate_w = std::cos(v[1]) * std::cos(v[2]) * v[7];
  if (form == MimicForm::kFull) {
    f->q.assign(v.begin() + kMimicRootDim, v.end());
    return form;
  }
  f->q = default_pose_;
  int at = kMimicRootDim;
  for (int k = 0; k < kTwistMimicJoints; ++k)
    if (form == MimicForm::kTwist || !IsWristRoll(k)) f->q[twist_to_policy_[k]] = v[at++];
  return form;
}

std::vector<double> MimicCodec::FromFrame(const ReferenceFrame& f, MimicForm form) const {
  if (form == MimicForm::kTwist2) {
    if (g1_to_policy_.empty()) throw Error("TWIST2's body stream needs the G1's 29 joints");
    std::vector<double> v = {f.lin_vel_b[0], f.lin_vel_b[1], f.root_height, f.rpy[0], f.rpy[1], f.yaw_rate_b};
    for (int k = 0; k < kG1BodyJoints; ++k) v.push_back(f.q[g1_to_policy_[k]]);
    return v;
  }
  std::vector<double> v = {f.root_height,  f.rpy[0],       f.rpy[1],       f.rpy[2],
                           f.lin_vel_b[0], f.lin_vel_b[1], f.lin_vel_b[2], f.yaw_rate_b};
  if (form == MimicForm::kFull) {
    v.insert(v.end(), f.q.begin(), f.q.end());
  } else {
    for (int k = 0; k < kTwistMimicJoints; ++k)
      if (form == MimicForm::kTwist || !IsWristRoll(k)) v.push_back(f.q[twist_to_policy_[k]]);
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
