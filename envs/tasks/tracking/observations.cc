#include "envs/tasks/tracking/observations.h"

#include <cmath>

#include "envs/common/error.h"
#include "envs/mujoco/quat.h"
#include "envs/robot/robot_mirror.h"
#include "envs/tasks/tracking/reference_frame.h"
#include "motion_data/motion_library.h"

namespace mimicpool {
namespace {

// One reference frame as the policy sees it, relative to the robot's heading (reference_frame.h).
void PutReferenceFrame(const ReferenceState& r, const TrackedState& s, const ObservationConfig& o, bool key_points,
                       ObsOut& out) {
  double rpy[3];
  quat::ToRollPitchYaw(r.root_quat, rpy);
  // Yaw rate: the z component of the angular velocity in the root frame (TWIST's) or in the world.
  double ang_w[3];
  mju_rotVecQuat(ang_w, r.ang_vel_b, r.root_quat);
  PutReferenceRoot(r.root_pos[2], rpy, s.rpy[2], r.lin_vel_b, o.root_yaw_rate ? r.ang_vel_b[2] : ang_w[2], out);
  for (double q : r.q) out.Put(q);
  if (key_points)
    for (double p : r.point_rel) out.Put(p);
}

// ---- Writers ----
void FutureReference(const ObsSource& src, ObsOut& out) {
  for (int step : src.cfg->obs.future_steps)
    PutReferenceFrame(src.reference(*src.time + step * src.cfg->robot.control_dt(), kRoot | kJoints | kPoints),
                      *src.state, src.cfg->obs, true, out);
}
// Where the reference's root will be relative to the robot's root, in the robot's heading frame (m, x y): the
// drift in the world that the reference frames (velocities, heights, angles) cannot show and that H2O's
// evaluation, in world coordinates, fails on.
void FutureRootOffset(const ObsSource& src, ObsOut& out) {
  const double c = std::cos(src.state->rpy[2]), s = std::sin(src.state->rpy[2]);
  for (int step : src.cfg->obs.future_steps) {
    const ReferenceState& r = src.reference(*src.time + step * src.cfg->robot.control_dt(), kRoot);
    const double dx = r.root_pos[0] - src.state->root_pos[0], dy = r.root_pos[1] - src.state->root_pos[1];
    out.Put(c * dx + s * dy);
    out.Put(-s * dx + c * dy);
  }
}
void NextReference(const ObsSource& src, ObsOut& out) {
  PutReferenceFrame(src.reference(*src.time + src.cfg->robot.control_dt(), kRoot | kJoints), *src.state, src.cfg->obs,
                    false, out);
}
void BaseAngVel(const ObsSource& src, ObsOut& out) {
  for (double v : src.state->ang_vel_b) out.Put(v);
}
void BaseRollPitch(const ObsSource& src, ObsOut& out) {
  out.Put(src.state->rpy[0]);
  out.Put(src.state->rpy[1]);
}
void ProjectedGravity(const ObsSource& src, ObsOut& out) {
  double g[3];
  quat::ProjectedGravity(src.state->root_quat, g);
  for (double v : g) out.Put(v);
}
void JointPos(const ObsSource& src, ObsOut& out) {
  for (size_t j = 0; j < src.state->q.size(); ++j) out.Put(src.state->q[j] - src.cfg->robot.default_pose[j]);
}
void JointVel(const ObsSource& src, ObsOut& out) {
  for (double v : src.state->qd) out.Put(v);
}
void LastAction(const ObsSource& src, ObsOut& out) {
  for (double v : *src.last_action) out.Put(v);
}
void BaseLinVel(const ObsSource& src, ObsOut& out) {
  for (double v : src.state->lin_vel_b) out.Put(v);
}
void RootHeight(const ObsSource& src, ObsOut& out) { out.Put(src.state->root_pos[2]); }
void KeyPoints(const ObsSource& src, ObsOut& out) {
  for (double v : src.state->point_rel) out.Put(v);
}
void FootContact(const ObsSource& src, ObsOut& out) {
  for (double v : src.state->foot_contact) out.Put(v);
}
void DrParameters(const ObsSource& src, ObsOut& out) {
  thread_local std::vector<float> v;  // no allocation per step
  v.resize(DrObservationDim(static_cast<int>(src.dr->kp_scale.size())));
  WriteDrObservation(*src.dr, src.cfg->robot.timestep, v.data());
  for (float x : v) out.Put(x);
}
void ProprioHistory(const ObsSource& src, ObsOut& out) {
  for (double v : *src.history) out.Put(v);
}

using Term = ObsTermWriter<ObsSource>;

// Builds a group's mirror block by block, in the order its terms write (the writers above).
class MirrorBuilder {
 public:
  MirrorBuilder(const RobotMirror& m, SignedPermutation* out) : m_(m), out_(out) {}
  void Same(int n = 1) {
    for (int i = 0; i < n; ++i) out_->Append(base_ + i, 1);
    base_ += n;
  }
  void Flip() { out_->Append(base_++, -1); }
  void Vector(const float* signs = kMirrorVector) {
    for (int k = 0; k < 3; ++k) out_->Append(base_ + k, signs[k]);
    base_ += 3;
  }
  void Joints(bool signed_values = true) {
    for (int j = 0; j < m_.joints.size(); ++j)
      out_->Append(base_ + m_.joints.index[j], signed_values ? m_.joints.sign[j] : 1);
    base_ += m_.joints.size();
  }
  void Points() {
    for (int p : m_.key_points)
      for (int k = 0; k < 3; ++k) out_->Append(base_ + 3 * p + k, kMirrorVector[k]);
    base_ += 3 * static_cast<int>(m_.key_points.size());
  }
  void Feet() {
    for (int f : m_.feet) out_->Append(base_ + f, 1);
    base_ += static_cast<int>(m_.feet.size());
  }
  // Root height, roll, pitch, yaw - robot yaw, linear velocity (3), yaw rate (PutReferenceRoot).
  void ReferenceRoot() {
    Same();
    Flip();
    Same();
    Flip();
    Vector();
    Flip();
  }
  void Proprio(bool projected_gravity) {
    Vector(kMirrorAxial);  // base_ang_vel
    if (projected_gravity) {
      Vector();
    } else {
      Flip();  // roll
      Same();  // pitch
    }
    Joints();  // joint_pos (q - default: the default pose is symmetric)
    Joints();  // joint_vel
    Joints();  // last_action
  }
  void Term(const ObsTerm& t, const TrackingConfig& c) {
    const int start = base_;
    const std::string& n = t.name;
    if (n == "future_reference") {
      for (size_t f = 0; f < c.obs.future_steps.size(); ++f) {
        ReferenceRoot();
        Joints();
        Points();
      }
    } else if (n == "priv_root_offset") {
      for (size_t f = 0; f < c.obs.future_steps.size(); ++f) {
        Same();
        Flip();
      }
    } else if (n == "next_reference") {
      ReferenceRoot();
      Joints();
    } else if (n == "base_ang_vel") {
      Vector(kMirrorAxial);
    } else if (n == "base_roll_pitch") {
      Flip();
      Same();
    } else if (n == "projected_gravity" || n == "priv_base_lin_vel") {
      Vector();
    } else if (n == "joint_pos" || n == "joint_vel" || n == "last_action") {
      Joints();
    } else if (n == "priv_root_height") {
      Same();
    } else if (n == "priv_key_points") {
      Points();
    } else if (n == "priv_foot_contact") {
      Feet();
    } else if (n == "priv_dr") {
      Same(3);        // friction, base mass, link mass
      Vector();       // CoM offset (root frame)
      Vector();       // gravity offset (world)
      Same(3);        // delay, mean Kp and Kd scale
      Joints(false);  // motor strength per joint
    } else if (n == "proprio_history") {
      for (int h = 0; h < c.obs.history; ++h) Proprio(c.obs.projected_gravity);
    } else {
      throw Error("observation term '" + n + "' has no mirror rule (envs/tasks/tracking/observations.cc)");
    }
    if (base_ - start != t.dim)
      throw Error("observation term '" + n + "': its mirror rule covers " + std::to_string(base_ - start) +
                  " values, the term has " + std::to_string(t.dim));
  }

 private:
  const RobotMirror& m_;
  SignedPermutation* out_;
  int base_ = 0;
};

}  // namespace

int FutureFrameDim(int num_joints, int num_points) { return kReferenceRootDim + num_joints + 3 * num_points; }
int NextFrameDim(int num_joints) { return kReferenceRootDim + num_joints; }

TrackingObs MakeTrackingObs(const TrackingConfig& config, int num_points, int dr_dim) {
  const int nj = config.robot.num_joints();
  const ObservationConfig& o = config.obs;
  TrackingObs obs;
  obs.future_frame_dim = FutureFrameDim(nj, num_points);
  const int nf = static_cast<int>(o.future_steps.size());
  std::string steps;
  for (int s : o.future_steps) steps += (steps.empty() ? "" : ",") + std::to_string(s);

  const std::vector<Term> proprio = {
      {{"base_ang_vel", 3, o.ang_vel_scale, o.noise_ang_vel, "root angular velocity, root frame (rad/s)"}, BaseAngVel},
      o.projected_gravity ? Term{{"projected_gravity", 3, 1.0, o.noise_gravity, "gravity direction in the root frame"},
                                 ProjectedGravity}
                          : Term{{"base_roll_pitch", 2, 1.0, o.noise_gravity, "root roll, pitch (rad)"}, BaseRollPitch},
      {{"joint_pos", nj, 1.0, o.noise_joint_pos, "q - q_default (rad), robot joint order"}, JointPos},
      {{"joint_vel", nj, o.joint_vel_scale, o.noise_joint_vel, "qdot (rad/s)"}, JointVel},
      {{"last_action", nj, 1.0, 0.0, "previous action"}, LastAction},
  };
  for (const auto& t : proprio) obs.proprio_dim += t.entry.dim;

  std::vector<Term> teacher = {
      {{"future_reference", nf * obs.future_frame_dim, 1.0, 0.0,
        std::to_string(nf) + " frames at steps +" + steps + "; per frame " + std::to_string(obs.future_frame_dim) +
            ": root height, roll, pitch, yaw - robot yaw, lin vel (ref root frame), yaw rate, joints, key points rel. "
            "root (heading frame)"},
       FutureReference}};
  if (o.root_offset)
    teacher.push_back({{"priv_root_offset", 2 * nf, 1.0, 0.0,
                        "reference root - robot root at the same steps, x y in the robot's heading frame (m)"},
                       FutureRootOffset});
  teacher.insert(teacher.end(), proprio.begin(), proprio.end());
  teacher.push_back({{"priv_base_lin_vel", 3, 1.0, 0.0, "root linear velocity, root frame (m/s)"}, BaseLinVel});
  teacher.push_back({{"priv_root_height", 1, 1.0, 0.0, "root z (m)"}, RootHeight});
  teacher.push_back(
      {{"priv_key_points", 3 * num_points, 1.0, 0.0, "key points relative to the root, heading frame (m)"}, KeyPoints});
  teacher.push_back(
      {{"priv_foot_contact", static_cast<int>(config.robot.feet.size()), 1.0, 0.0, "foot touches the floor (0/1)"},
       FootContact});
  teacher.push_back({{"priv_dr", dr_dim, 1.0, 0.0,
                      "friction, base mass, link mass, CoM (3), gravity offset (3), delay (s), mean Kp, mean Kd scale, "
                      "motor strength per joint"},
                     DrParameters});

  std::vector<Term> student = {
      {{"next_reference", NextFrameDim(nj), 1.0, 0.0,
        "reference at step +1: root height, roll, pitch, yaw - robot yaw, lin vel, yaw rate, joints"},
       NextReference}};
  student.insert(student.end(), proprio.begin(), proprio.end());
  student.push_back({{"proprio_history", o.history * obs.proprio_dim, 1.0, 0.0,
                      std::to_string(o.history) + " past frames of the 5 terms above (oldest first, noisy)"},
                     ProprioHistory});

  obs.AddGroup("teacher", teacher, false, "the critic of teacher and student reads this group");
  obs.AddGroup("student", student, true);
  const RobotMirror mirror = MakeRobotMirror(config.robot);
  if (!mirror.empty()) {
    for (const ObsGroup& g : obs.layout.groups) {
      obs.mirrors.emplace_back();
      MirrorBuilder b(mirror, &obs.mirrors.back());
      for (const ObsTerm& t : g.terms) b.Term(t, config);
    }
  }
  return obs;
}

}  // namespace mimicpool
