// A skeleton map: how one mocap skeleton (a studio's BVH joint names, axes and units) becomes targets
// on the robot. Data, not code: configs/retarget/<skeleton>.toml, documented in docs/retargeting.md.
#pragma once

#include <array>
#include <string>
#include <utility>
#include <vector>

namespace mimicpool {

// A human joint's world position drives a robot point (body origin or site) in the IK.
struct PositionTarget {
  std::string name;   // the [targets.<name>] table
  std::string human;  // BVH joint
  std::string robot;  // robot body or site
  double weight = 1;  // IK weight (1/m)
  // The joint's target is its anchor's target (the nearest ancestor joint that is a target, else the
  // root) plus the human segment between them, scaled by the clip's scale times this multiplier.
  // 0 = "auto": the multiplier that gives the segment the robot's length in its zero pose (limb
  // proportions differ: the G1's torso is long for its legs).
  double scale = 0;
  // Rigid on the root frame: the robot's own zero-pose offset from the hip midpoint, turned by the
  // root frame (the pelvis and hips: a human pelvis is narrower than the G1's 0.23 m between hip joints).
  bool rigid = false;
  bool key_point = false;  // counted in the reported retargeting error (hands, elbows, knees, ankles, head)
};

// An orientation target: the robot body's frame built from two directions between human joints.
// Each axis is "from>to" (the direction from joint `from` to joint `to`), "world" (world z, for
// the up axis) or empty (the axis that completes the right-handed frame). The primary axis is kept
// exactly; the other is orthogonalised against it.
struct FrameTarget {
  std::string name;
  std::string robot;                               // robot body
  double weight = 1;                               // IK weight (1/rad)
  std::array<std::array<std::string, 2>, 3> axes;  // per axis x, y, z: {from, to}, {"world", ""} or {"", ""}
  int primary = 0;                                 // 0 x, 1 y, 2 z
};

struct SkeletonMap {
  std::string path;   // the config file (for messages and provenance)
  std::string name;   // e.g. "cmu"
  int up_axis = 1;    // 1: Y up (file's y is up), 2: Z up
  double unit_m = 0;  // metres per file unit; 0 = detect from the skeleton's height
  std::string root;   // pelvis joint: its position is the root of the scaling
  // Per foot in the robot's `feet` order: ankle and toe joints (stance detection, feet on the floor).
  std::vector<std::array<std::string, 2>> feet;
  // Left and right legs: hip, knee, ankle joints (leg length for the scale and the height estimate).
  std::vector<std::array<std::string, 3>> legs;
  std::string scale_rule = "leg";  // "leg": robot leg / human leg; "height": robot_height / human height
  double height_m = 0;             // the human's height; 0 = estimate from the legs (hip-ankle = 0.491 H)
  double robot_height_m = 1.32;    // for the "height" rule (the G1 is 1.32 m tall)
  // Auto-scaled thigh and shank targets at this fraction of the robot's segment lengths: a human walks
  // on nearly straight knees, which on the robot sits at the knee's singularity and its 0 rad bound.
  double leg_reach = 0.95;
  std::vector<PositionTarget> targets;
  std::vector<FrameTarget> frames;
  // IK (damped least squares on the robot model, joint limits as hard bounds).
  int iterations = 8;              // per frame (warm-started from the previous frame)
  int orientation_iterations = 0;  // GMR-style first stage per frame: orientations, positions at 0.1 weight; off:
                                   // warm-started, it changed no clip by 0.1 mm (docs/retargeting.md)
  double damping = 1e-3;           // Levenberg-Marquardt damping
  double posture_weight = 0.05;    // pull toward the robot's default pose (1/rad): keeps the natural branch
  double rate_weight = 0.2;        // pull toward the previous frame's pose (1/rad): smooth through gimbal points
  double tolerance = 1e-5;
  // Joint ranges for the IK only (rad), intersected with the model's: the G1's hips turn +-2.8 rad,
  // where a human hip turns about +-0.8, and a three-joint hip reaches many poses in two branches.
  std::vector<std::pair<std::string, std::array<double, 2>>>
      ranges;  // stop when the step's largest joint change is below this (rad or m)
  // Contacts and smoothing.
  double stance_height_m = 0.03;   // scaled human ankle and toe heights above their stance levels that are still stance
  double stance_speed_mps = 0.35;  // ankle speed below which a low foot is in stance
  int min_phase_frames = 3;        // shorter stance or swing phases are merged into their neighbours
  double swing_clearance_m = 0.015;   // lowest point of a swinging foot at least this far above the floor
  int blend_frames = 4;               // frames over which a pinned foot is blended in and out
  double foot_weight = 10;            // IK weight of a pinned foot's position and orientation
  double swing_foot_weight = 0.3;     // IK weight (1/rad) of a swinging foot's flat orientation at the human heading
  double smoothing_sigma_frames = 1;  // zero-lag Gaussian smoothing of the targets (output frames)
};

// Reads and checks a skeleton map; `overrides` are "key=value" (e.g. "skeleton.unit_m=0.01").
// Errors name the file and key.
SkeletonMap LoadSkeletonMap(const std::string& path, const std::vector<std::string>& overrides = {});

// Metres per unit of a named unit ("m", "cm", "mm", "inch"); throws for other names.
double UnitMetres(const std::string& unit, const std::string& where);

}  // namespace mimicpool
