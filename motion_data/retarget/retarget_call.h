// What the two halves of the retargeter share (retargeter.cc: the source side, stages 1-5; retarget_solve.cc:
// the robot side, stages 6-8): one Retarget call's state, and the frame builder both use. Internal to them.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "motion_data/retarget/body_ik.h"
#include "motion_data/retarget/foot_contacts.h"
#include "motion_data/retarget/retargeter.h"

namespace mimicpool {
namespace retarget_detail {

// The quaternion (w first) of a turn by `yaw` (rad) about z.
void YawQuat(double yaw, double* q);
// Rotation (row-major) of a frame target from the joint positions of one frame (J, 3); false where a
// direction is degenerate. `pitch` (rad) is taken off the elevation of the x axis (a foot's stance pitch).
bool BuildFrame(const FrameTarget& spec, const std::array<std::array<int, 2>, 3>& joints, const double* pos,
                double pitch, double* mat);

}  // namespace retarget_detail

// One Retarget call: the stages in the order Retarget runs them, each leaving its results in the members
// below for the next. BVH joints are indices into bvh.joints; joint paths are (frames, J, 3).
struct Retargeter::Call {
  Call(const Retargeter& rt, const BvhClip& bvh, const RetargetOptions& options)
      : rt(rt), map(rt.map_), robot(*rt.robot_), bvh(bvh), options(options), m(rt.robot_->model()),
        J(static_cast<int>(bvh.joints.size())) {}

  // Index of the BVH joint `joint` (the map's `key` names it); throws naming the file's joints.
  int Need(const std::string& joint, const std::string& key) const;
  void ResolveJoints();
  void SourceInMetres();
  void DropCalibrationFrame();
  void Resample();
  void ChooseScale();
  void AnchorSegments();
  void ScaleAboutRoot();
  void Smooth();
  void FindStance();
  void PlanFootTargets();
  void SolveIk();
  void SolveFrame(BodyIk& ik, int f, bool cold);
  void SetTargets(int f);
  void SetFootTargets(int f);
  void StartFromDefaultPose();
  void LiftSwingFeet(BodyIk& ik, int f, const IkOptions& opt);
  void FixRootHeight();
  MotionClip Clip();
  void TraceColumns();
  void TraceFrame(int f, const double* q, int nj);
  void AddErrors(int f, double* err_sum, long* err_count);

  JointPaths Paths() const { return JointPaths{&P, n, stride}; }
  const double* at(int k, int j) const { return P.data() + k * stride + 3 * j; }
  double RootYaw(int f) const;

  const Retargeter& rt;
  const SkeletonMap& map;
  const Robot& robot;
  const BvhClip& bvh;
  const RetargetOptions& options;
  const mjModel* m;
  const int J;
  // The map's joints in the BVH.
  int root = -1;
  std::vector<int> target_joint;                               // per map target
  std::vector<std::array<std::array<int, 2>, 3>> frame_joint;  // per map frame, per axis: from, to (-1: none)
  std::vector<std::array<int, 2>> foot_joint;                  // per foot: ankle, toe
  std::vector<std::array<int, 3>> leg_joint;                   // per leg: hip, knee, ankle
  // Source frames: S in the file, the first `first` dropped; their joint positions (metres, z up).
  int S = 0, first = 0, S_used = 0;
  std::vector<double> src;
  double leg_units = 0, unit = 0, src_fps = 0;
  // The n output frames' joint paths: resampled, then scaled, smoothed and put on the robot's floor.
  int n = 0;
  size_t stride = 0;  // 3 J
  std::vector<double> P;
  double height = 0, scale = 0;
  std::vector<int> joint_target, anchor;  // per joint: its map target (-1: none); the joint it hangs from
  std::vector<double> mult;               // per joint: its segment's scale multiplier
  // Per foot.
  size_t nfeet = 0;
  std::vector<std::vector<char>> stance;
  FootPlan plan;
  std::vector<double> toe_out;
  // IK: the robot's poses (n, nq), the targets of the frame being solved, and the pose in d.
  int nq = 0, root_qadr = 0;
  DataPtr data;
  mjData* d = nullptr;
  std::vector<double> Q;
  std::vector<IkPoint> points;
  std::vector<IkOrientation> frames;
  std::vector<double> previous;
  long iterations = 0;
  RetargetReport r;
};

}  // namespace mimicpool
