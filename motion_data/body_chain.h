// World positions of a robot's bodies for a root pose and joint angles, without an mjData: the motion library's
// reference bodies, asked for every env step. The chain is flattened once (each body's parent, offset and
// rest orientation; each hinge's half-angle terms), so a pose costs one sine and cosine per hinge and a few
// quaternion products per body, and equals mj_kinematics's xpos to rounding.
#pragma once

#include <vector>

#include "envs/robot/robot.h"

namespace mimicpool {

class BodyChain {
 public:
  explicit BodyChain(const Robot& robot);
  // xpos (nbody x 3, the world's first) and xquat (nbody x 4, w-first) for the root pose (w-first quaternion,
  // normalised here) and the robot's joint angles (config order); joints outside the robot's list at their rest
  // pose. The vectors are resized as needed (no allocation once sized).
  void Positions(const double root_pos[3], const double root_quat[4], const double* joints, std::vector<double>* xpos,
                 std::vector<double>* xquat) const;

 private:
  struct Body {
    int parent = 0;
    int joint = -1;  // index into the robot's joints of the body's hinge; -1: fixed (or at its rest pose)
    bool root = false, anchored = false;
    double pos[3], quat[4];  // offset in the parent, rest orientation (a fixed body: including its hinge at rest)
    double turn[4];          // quat (x) (0, axis): a hinge at angle a turns the body to cos(a/2) quat + sin(a/2) turn
    double anchor[3];        // the hinge's anchor in the body (MuJoCo's jnt_pos), when not at the origin
  };
  static constexpr int kMaxJoints = 128;  // more: the generic path
  const Robot* robot_;
  std::vector<Body> bodies_;  // bodies 1 .. nbody-1
  bool generic_ = false;      // a joint this chain does not flatten (ball, slide, several per body): generic FK
};

}  // namespace mimicpool
