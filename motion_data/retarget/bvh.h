// BVH motion capture files: the hierarchy (joints, offsets, channels, End Sites) and the MOTION block,
// and forward kinematics of a frame. Values stay in the file's units and axes; the retargeter converts
// them (retarget_config.h says how).
//
// Conventions of this reader (the common ones; BVH has no formal specification):
// - A joint's local rotation is the product of its rotation channels in the order listed: for
//   "Zrotation Xrotation Yrotation" R = Rz * Rx * Ry (intrinsic), angles in degrees.
// - Position channels, where a joint has them, *replace* its OFFSET as the local translation (exporters
//   that give every joint six channels, like Bandai Namco's, repeat the offset there). Without them the
//   OFFSET is the translation.
// - A child's world pose is parent * (translation, rotation); End Sites are joints without channels.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace mimicpool {

enum class BvhChannel { kXpos, kYpos, kZpos, kXrot, kYrot, kZrot };

struct BvhJoint {
  std::string name;  // End Sites are named "<parent>_end"
  int parent = -1;   // index into BvhSkeleton::joints, -1 for the root
  std::array<double, 3> offset{};
  std::vector<BvhChannel> channels;
  int first_channel = 0;  // column of its first channel in a frame row
  bool end_site = false;
};

struct BvhClip {
  std::string source;            // file path (for messages)
  std::vector<BvhJoint> joints;  // parents before children
  int num_channels = 0;
  double frame_time = 0;  // s
  int num_frames = 0;
  std::vector<double> values;                // (num_frames, num_channels), degrees and file units
  int Find(const std::string& joint) const;  // -1 if absent
  double fps() const { return 1.0 / frame_time; }
};

// Parses BVH text; `source` names it in errors ("<source>:<line>: expected ..., got ...").
BvhClip ParseBvh(const std::string& text, const std::string& source);
// Reads and parses a file (errors name the file and line).
BvhClip ReadBvh(const std::string& path);

// World pose of every joint: positions (J, 3) in file units, rotations (J, 9) row-major matrices.
struct BvhPose {
  std::vector<double> pos, rot;
};

// Forward kinematics of one frame row (num_channels values).
void BvhForward(const BvhClip& clip, const double* row, BvhPose* pose);

// Local rotation (row-major 3x3) of a joint from its rotation channels' angles (degrees), in order.
void BvhLocalRotation(const BvhJoint& joint, const double* row, double* r);

}  // namespace mimicpool
