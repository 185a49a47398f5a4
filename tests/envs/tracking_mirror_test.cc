// The tracking task's left <-> right mirror: the observation of the mirrored state is the mirror of the
// observation in every group (and of the privileged DR block), and the task has no mirror when the sides differ.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "envs/common/random.h"
#include "envs/robot/robot_mirror.h"
#include "tracking_fixture.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::kQuiet;
using ::mimicpool::testing::SlotBuffers;
using ::mimicpool::testing::TestShared;
using ::mimicpool::testing::TestTaskConfig;

// A clip that moves the root sideways and turns it, with every joint moving, and its left <-> right mirror.
std::shared_ptr<MotionLibrary> ClipAndItsMirror(std::shared_ptr<const Robot> robot) {
  const RobotMirror mirror = MakeRobotMirror(robot->config());
  DataPtr d = MakeData(robot->model());
  PlaceOnFloor(*robot, d.get());
  MotionDataset ds;
  ds.robot = robot->config().name;
  ds.joint_names = robot->config().joint_names;
  MotionClip clip, mirrored;
  clip.name = "turn_and_sway";
  mirrored.name = "turn_and_sway_mirrored";
  clip.fps = mirrored.fps = 1.0 / robot->config().control_dt();
  const int nj = robot->num_joints();
  for (int f = 0; f < 150; ++f) {
    const double t = f / clip.fps, yaw = 0.4 * t;
    double pos[3] = {0.3 * t, 0.1 * std::sin(2 * t), d->qpos[2] - 0.02 * std::sin(t)};
    double quat[4] = {std::cos(yaw / 2), 0.03 * std::sin(t), 0.02, std::sin(yaw / 2)};
    mju_normalize4(quat);
    std::vector<double> q(nj);
    for (int j = 0; j < nj; ++j) q[j] = robot->config().default_pose[j] + 0.15 * std::sin(t * (1 + 0.1 * j) + j);
    clip.root_pos.insert(clip.root_pos.end(), pos, pos + 3);
    clip.root_quat.insert(clip.root_quat.end(), quat, quat + 4);
    clip.joint_pos.insert(clip.joint_pos.end(), q.begin(), q.end());
    MirrorPose(mirror, pos, quat, q.data());
    mirrored.root_pos.insert(mirrored.root_pos.end(), pos, pos + 3);
    mirrored.root_quat.insert(mirrored.root_quat.end(), quat, quat + 4);
    mirrored.joint_pos.insert(mirrored.joint_pos.end(), q.begin(), q.end());
  }
  ds.clips = {clip, mirrored};
  MotionLibraryOptions o;
  o.kinematics.fps = clip.fps;
  return std::make_shared<MotionLibrary>(robot, std::vector<MotionDataset>{ds}, o);
}

// The observation of the mirrored state (the mirrored clip, played from the same time) is the mirror of
// the observation, in every group; mirrored actions keep it so. Mirroring twice is the identity.
TEST(TrackingEnv, MirroredStateObservesTheMirrorOfTheObservation) {
  for (const bool gravity : {false, true}) {
    std::vector<std::string> o = kQuiet;
    o.push_back(gravity ? "observations.projected_gravity=true" : "observations.projected_gravity=false");
    // The root offsets (x same, y flipped per frame) ride with the second case.
    o.push_back(gravity ? "observations.root_offset=true" : "observations.root_offset=false");
    const TrackingConfig c = TestTaskConfig(o);
    auto robot = Robot::Load(c.robot);
    auto shared = MakeTrackingShared(c, ClipAndItsMirror(robot));
    const EnvSpec& spec = shared->spec;
    ASSERT_TRUE(spec.action_mirror.IsInvolution());
    for (const ObsGroupSpec& g : spec.obs_groups) {
      ASSERT_EQ(g.mirror.size(), g.dim) << g.name;
      EXPECT_TRUE(g.mirror.IsInvolution()) << g.name;
    }
    TrackingEnv a(shared, 1, 0), b(shared, 2, 1);
    SlotBuffers sa(spec), sb(spec);
    a.QueueClip(0, 0.7);
    b.QueueClip(1, 0.7);
    a.Reset(sa.slot);
    b.Reset(sb.slot);
    std::mt19937_64 rng(5);
    std::vector<float> act(29), mirrored_act(29), want;
    for (int step = 0; step <= 3; ++step) {
      for (size_t g = 0; g < spec.obs_groups.size(); ++g) {
        const ObsGroupSpec& gs = spec.obs_groups[g];
        want.resize(gs.dim);
        gs.mirror.Apply(sa.obs[g].data(), want.data());
        // Exact at the reset up to float rounding; after steps, contact friction (a pyramid whose edges do
        // not mirror) leaves small differences.
        const double tol = step == 0 ? 2e-5 : 2e-2;
        for (int i = 0; i < gs.dim; ++i)
          ASSERT_NEAR(sb.obs[g][i], want[i], tol * (1 + std::abs(want[i])))
              << gs.name << " index " << i << " after " << step << " steps (gravity " << gravity << ")\n"
              << shared->obs.layout.ToText();
      }
      for (float& x : act) x = static_cast<float>(0.6 * (2 * Uniform01(rng) - 1));
      spec.action_mirror.Apply(act.data(), mirrored_act.data());
      a.Step(act.data(), sa.slot);
      b.Step(mirrored_act.data(), sb.slot);
      ASSERT_FALSE(sa.terminated || sb.terminated);
    }
  }
  // The privileged DR block (constant in the quiet runs above): the observation of the mirrored sample (CoM
  // and gravity offsets with y flipped, per-joint scales swapped between the sides) is its mirror.
  {
    const TrackingConfig c = TestTaskConfig();
    auto shared = MakeTrackingShared(c, ClipAndItsMirror(Robot::Load(c.robot)));
    const ObsGroupSpec& teacher = shared->spec.obs_groups[0];
    const int at = shared->obs.layout.group("teacher").Offset("priv_dr"), n = DrObservationDim(29);
    const RobotMirror mirror = MakeRobotMirror(c.robot);
    std::mt19937_64 rng(8);
    DrSample dr, mirrored;
    dr.friction = 0.7;
    dr.base_mass = 1.5;
    dr.link_mass = 1.1;
    for (int k = 0; k < 3; ++k) dr.base_com[k] = 0.02 * (k + 1), dr.gravity[k] = 0.05 * (k + 1);
    dr.delay_substeps = 3;
    for (int j = 0; j < 29; ++j) {
      dr.kp_scale.push_back(0.8 + 0.4 * Uniform01(rng));
      dr.kd_scale.push_back(0.8 + 0.4 * Uniform01(rng));
      dr.strength.push_back(0.8 + 0.4 * Uniform01(rng));
    }
    mirrored = dr;
    for (int k = 0; k < 3; ++k) mirrored.base_com[k] *= kMirrorVector[k], mirrored.gravity[k] *= kMirrorVector[k];
    for (int j = 0; j < 29; ++j) {
      mirrored.kp_scale[j] = dr.kp_scale[mirror.joints.index[j]];
      mirrored.kd_scale[j] = dr.kd_scale[mirror.joints.index[j]];
      mirrored.strength[j] = dr.strength[mirror.joints.index[j]];
    }
    std::vector<float> row(teacher.dim, 0.f), row_mirror(teacher.dim), want(teacher.dim, 0.f);
    WriteDrObservation(dr, 0.002, &row[at]);
    WriteDrObservation(mirrored, 0.002, &want[at]);
    teacher.mirror.Apply(row.data(), row_mirror.data());
    for (int i = at; i < at + n; ++i) EXPECT_NEAR(row_mirror[i], want[i], 1e-6) << "priv_dr index " << i - at;
  }
  // A joint fixed on one side only: the task has no mirror.
  auto one_sided = TestShared({"task.fixed_joints=[\"left_wrist_roll_joint\"]"});
  EXPECT_TRUE(one_sided->spec.action_mirror.empty());
  EXPECT_TRUE(one_sided->spec.obs_groups[0].mirror.empty());
  EXPECT_EQ(one_sided->spec.no_mirror_reason,
            "task.fixed_joints holds left_wrist_roll_joint but not its mirror right_wrist_roll_joint");
  EXPECT_FALSE(TestShared({"task.fixed_joints=[\"left_wrist_roll_joint\", \"right_wrist_roll_joint\"]"})
                   ->spec.action_mirror.empty());
}

}  // namespace
}  // namespace mimicpool
