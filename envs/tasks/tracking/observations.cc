#include "envs/tasks/tracking/observations.h"

#include <cstdio>
#include <sstream>

#include <nlohmann/json.hpp>

#include "envs/common/error.h"

namespace mimicpool {

int FutureFrameDim(int num_joints, int num_points) { return 1 + 2 + 1 + 3 + 1 + num_joints + 3 * num_points; }
int NextFrameDim(int num_joints) { return 1 + 2 + 1 + 3 + 1 + num_joints; }

int ObsGroup::Offset(const std::string& term) const {
  int offset = 0;
  for (const auto& t : terms) {
    if (t.name == term) return offset;
    offset += t.dim;
  }
  return -1;
}

const ObsGroup& ObsLayout::group(const std::string& name) const {
  for (const auto& g : groups)
    if (g.name == name) return g;
  throw Error("observation layout has no group '" + name + "'");
}

ObsLayout MakeObsLayout(const TrackingConfig& config, int num_points, int dr_dim) {
  const int nj = config.robot.num_joints();
  const ObservationConfig& o = config.obs;
  ObsLayout layout;
  layout.future_frame_dim = FutureFrameDim(nj, num_points);
  const int nf = static_cast<int>(o.future_steps.size());
  std::string steps;
  for (int s : o.future_steps) steps += (steps.empty() ? "" : ",") + std::to_string(s);

  const int orient_dim = o.projected_gravity ? 3 : 2;
  std::vector<ObsTerm> proprio = {
      {ObsTermId::kBaseAngVel, "base_ang_vel", 3, o.ang_vel_scale, o.noise_ang_vel, "root angular velocity, root frame (rad/s)"},
      {ObsTermId::kBaseOrientation, o.projected_gravity ? "projected_gravity" : "base_roll_pitch", orient_dim, 1.0,
       o.noise_gravity, o.projected_gravity ? "gravity direction in the root frame" : "root roll, pitch (rad)"},
      {ObsTermId::kJointPos, "joint_pos", nj, 1.0, o.noise_joint_pos, "q - q_default (rad), robot joint order"},
      {ObsTermId::kJointVel, "joint_vel", nj, o.joint_vel_scale, o.noise_joint_vel, "qdot (rad/s)"},
      {ObsTermId::kLastAction, "last_action", nj, 1.0, 0.0, "previous action"},
  };
  for (const auto& t : proprio) layout.proprio_dim += t.dim;

  ObsGroup teacher{"teacher", {}, 0, false};
  teacher.terms.push_back({ObsTermId::kFutureReference, "future_reference", nf * layout.future_frame_dim, 1.0, 0.0,
                           std::to_string(nf) + " frames at steps +" + steps + "; per frame " +
                               std::to_string(layout.future_frame_dim) +
                               ": root height, roll, pitch, yaw - robot yaw, lin vel (ref root frame), yaw rate, "
                               "joints, key points rel. root (heading frame)"});
  for (const auto& t : proprio) teacher.terms.push_back(t);
  teacher.terms.push_back({ObsTermId::kPrivBaseLinVel, "priv_base_lin_vel", 3, 1.0, 0.0, "root linear velocity, root frame (m/s)"});
  teacher.terms.push_back({ObsTermId::kPrivRootHeight, "priv_root_height", 1, 1.0, 0.0, "root z (m)"});
  teacher.terms.push_back({ObsTermId::kPrivKeyPoints, "priv_key_points", 3 * num_points, 1.0, 0.0,
                           "key points relative to the root, heading frame (m)"});
  teacher.terms.push_back({ObsTermId::kPrivFootContact, "priv_foot_contact", static_cast<int>(config.robot.feet.size()), 1.0, 0.0,
                           "foot touches the floor (0/1)"});
  teacher.terms.push_back({ObsTermId::kPrivDr, "priv_dr", dr_dim, 1.0, 0.0,
                           "friction, base mass, link mass, CoM (3), gravity offset (3), delay (s), mean Kp, mean Kd scale, motor strength per joint"});

  ObsGroup student{"student", {}, 0, true};
  student.terms.push_back({ObsTermId::kNextReference, "next_reference", NextFrameDim(nj), 1.0, 0.0,
                           "reference at step +1: root height, roll, pitch, yaw - robot yaw, lin vel, yaw rate, joints"});
  for (const auto& t : proprio) student.terms.push_back(t);
  student.terms.push_back({ObsTermId::kProprioHistory, "proprio_history", o.history * layout.proprio_dim, 1.0, 0.0,
                           std::to_string(o.history) + " past frames of the 5 terms above (oldest first, noisy)"});

  for (ObsGroup* g : {&teacher, &student}) {
    for (const auto& t : g->terms) g->dim += t.dim;
    layout.groups.push_back(*g);
  }
  return layout;
}

std::string ObsLayout::ToText() const {
  std::ostringstream os;
  char line[512];
  for (const auto& g : groups) {
    os << "group " << g.name << ": " << g.dim << " floats" << (g.noisy ? " (with sensor noise)" : "")
       << (g.name == "teacher" ? "  [the critic of teacher and student reads this group]" : "") << "\n";
    std::snprintf(line, sizeof line, "  %-20s %7s %6s %7s %7s  %s\n", "term", "offset", "size", "scale", "noise", "what");
    os << line;
    int offset = 0;
    for (const auto& t : g.terms) {
      std::snprintf(line, sizeof line, "  %-20s %7d %6d %7.3g %7.3g  %s\n", t.name.c_str(), offset, t.dim, t.scale,
                    g.noisy ? t.noise : 0.0, t.what.c_str());
      os << line;
      offset += t.dim;
    }
    os << "\n";
  }
  return os.str();
}

std::string ObsLayout::ToJson() const {
  nlohmann::json j;
  j["proprio_dim"] = proprio_dim;
  j["future_frame_dim"] = future_frame_dim;
  for (const auto& g : groups) {
    nlohmann::json jg;
    jg["dim"] = g.dim;
    jg["noisy"] = g.noisy;
    int offset = 0;
    for (const auto& t : g.terms) {
      jg["terms"].push_back({{"name", t.name}, {"offset", offset}, {"size", t.dim}, {"scale", t.scale},
                             {"noise", g.noisy ? t.noise : 0.0}, {"what", t.what}});
      offset += t.dim;
    }
    j["groups"][g.name] = jg;
  }
  return j.dump(2);
}

}  // namespace mimicpool
