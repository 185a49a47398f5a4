#include "trainer/deploy/state_publisher.h"

#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>

#include "envs/common/error.h"
#include "trainer/deploy/twist_mimic.h"

namespace mimicpool {
namespace {

std::string StateJson(double t, const char* status, const RobotState& s) {
  nlohmann::json j;
  j["t"] = t;
  j["status"] = status;
  j["root_pos"] = std::vector<double>(s.root_pos, s.root_pos + 3);
  j["root_quat_wxyz"] = std::vector<double>(s.root_quat, s.root_quat + 4);
  j["rpy"] = std::vector<double>(s.rpy, s.rpy + 3);
  j["ang_vel_b"] = std::vector<double>(s.ang_vel_b, s.ang_vel_b + 3);
  j["q"] = s.q;
  j["qd"] = s.qd;
  return j.dump();
}

std::string Array(const std::vector<double>& v) { return JsonArray(v.data(), v.size()); }

}  // namespace

StatePublisher::StatePublisher(std::string stack, std::string prefix, std::string robot_suffix,
                               const std::vector<std::string>& joint_names, std::vector<double> default_pose)
    : stack_(std::move(stack)), prefix_(std::move(prefix)), suffix_(std::move(robot_suffix)),
      default_pose_(std::move(default_pose)) {
  if (stack_ != "twist" && stack_ != "twist2")
    throw Error("serve --wire: '" + stack_ + "' is not a stack (expected twist or twist2)");
  for (const std::string& n : joint_names) ankle_.push_back(n.find("ankle") != std::string::npos);
  if (stack_ == "twist2")
    for (const char* name : kG1BodyJointNames) {
      const auto it = std::find(joint_names.begin(), joint_names.end(), name);
      if (it == joint_names.end())
        throw Error(std::string("serve --wire twist2: the policy has no joint '") + name + "' of the G1's 29");
      g1_index_.push_back(static_cast<int>(it - joint_names.begin()));
    }
}

std::vector<std::pair<std::string, std::string>> StatePublisher::Step(const PublishedState& p) const {
  const RobotState& s = *p.robot;
  std::vector<std::pair<std::string, std::string>> kv = {{"state_" + prefix_, StateJson(p.t_s, p.status, s)},
                                                         {"targets_" + prefix_, Array(*p.targets)},
                                                         {"status_" + prefix_, p.status}};
  if (stack_ == "twist") {
    std::vector<double> v;
    for (double w : s.ang_vel_b) v.push_back(0.25 * w);
    v.push_back(s.rpy[0]);
    v.push_back(s.rpy[1]);
    for (size_t j = 0; j < s.q.size(); ++j) v.push_back(s.q[j] - default_pose_[j]);
    for (size_t j = 0; j < s.qd.size(); ++j) v.push_back(ankle_[j] ? 0.0 : 0.05 * s.qd[j]);
    v.insert(v.end(), p.last_action->begin(), p.last_action->end());
    kv.emplace_back("state_body_g1", Array(v));
    return kv;
  }
  std::vector<double> body(s.ang_vel_b, s.ang_vel_b + 3);
  body.push_back(s.rpy[0]);
  body.push_back(s.rpy[1]);
  for (int i : g1_index_) body.push_back(s.q[i]);
  kv.emplace_back("state_body_" + suffix_, Array(body));
  const char* names[3] = {"state_hand_left_", "state_hand_right_", "state_neck_"};
  const size_t sizes[3] = {7, 7, 2};
  for (int i = 0; i < 3; ++i) {
    const std::vector<double>* h = p.hands[i];
    kv.emplace_back(names[i] + suffix_, Array(h && !h->empty() ? *h : std::vector<double>(sizes[i], 0.0)));
  }
  const long long ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                           std::chrono::system_clock::now().time_since_epoch())
                           .count();
  kv.emplace_back("t_state", std::to_string(ms));
  return kv;
}

std::vector<std::pair<std::string, std::string>> StatePublisher::Signals(bool serving) const {
  if (stack_ != "twist2") return {};
  return {{"motion_start_signal", serving ? "1" : "0"}, {"motion_exit_signal", serving ? "0" : "1"}};
}

}  // namespace mimicpool
