// The env pool and the tracking task: layout, determinism, resets, DR, pushes, blow-ups.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>

#include "envs/common/random.h"
#include "envs/core/env_pool.h"
#include "envs/tasks/tracking/tracking_task.h"
#include "tracking_fixture.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::kQuiet;
using ::mimicpool::testing::MakeTrackingPool;
using ::mimicpool::testing::ResumesExactly;
using ::mimicpool::testing::SlotBuffers;
using ::mimicpool::testing::TestShared;
using ::mimicpool::testing::TestTaskConfig;

TEST(TrackingLayout, GroupSizesFollowFromTheTerms) {
  auto shared = TestShared();
  const int nj = 29, nk = 9;
  const int frame = 1 + 2 + 1 + 3 + 1 + nj + 3 * nk;  // 64
  const int proprio = 3 + 2 + 3 * nj;                 // 92
  EXPECT_EQ(shared->obs.future_frame_dim, frame);
  EXPECT_EQ(shared->obs.proprio_dim, proprio);
  EXPECT_EQ(shared->obs.layout.group("teacher").dim, 20 * frame + proprio + 3 + 1 + 3 * nk + 2 + DrObservationDim(nj));
  EXPECT_EQ(shared->obs.layout.group("student").dim, (frame - 3 * nk) + proprio + 10 * proprio);
  EXPECT_EQ(shared->spec.action_dim, 29);
  EXPECT_EQ(shared->obs.layout.group("teacher").Offset("joint_pos"), 20 * frame + 3 + 2);
  // Projected gravity adds one float per proprio frame.
  auto g = TestShared({"observations.projected_gravity=true"});
  EXPECT_EQ(g->obs.proprio_dim, proprio + 1);
  EXPECT_NE(shared->obs.layout.ToText().find("future_reference"), std::string::npos);
  // An exported student's description names the history term and how the caller keeps it.
  const TaskPolicyFields student = TrackingTask(shared).PolicyFields("student");
  EXPECT_EQ(student.obs_dim, shared->obs.layout.group("student").dim);
  EXPECT_EQ(student.obs_terms.back().name, "proprio_history");
  EXPECT_EQ(student.obs_terms.back().offset, shared->obs.layout.group("student").Offset("proprio_history"));
  ASSERT_TRUE(student.obs_history.has_value());
  EXPECT_NE(student.obs_history->find("the last 10 proprioception frames"), std::string::npos);
  // The evaluation's failure criterion travels with the policy: H2O's 0.5 m, or the config's.
  ASSERT_TRUE(student.eval_failure_distance_m.has_value());
  EXPECT_DOUBLE_EQ(*student.eval_failure_distance_m, 0.5);
  const TaskPolicyFields strict =
      TrackingTask(TestShared({"termination.eval_body_error=0.3"})).PolicyFields("teacher");
  ASSERT_TRUE(strict.eval_failure_distance_m.has_value());
  EXPECT_DOUBLE_EQ(*strict.eval_failure_distance_m, 0.3);
}

TEST(TrackingLayout, AWriterThatDisagreesWithItsLayoutEntryIsNamed) {
  auto shared = TestShared();
  // Swap the writers of two terms of different sizes (base_ang_vel: 3, joint_pos: 29).
  auto& teacher = shared->obs.writers[0];
  const ObsGroup& g = shared->obs.layout.group("teacher");
  int ang = -1, pos = -1;
  for (size_t k = 0; k < g.terms.size(); ++k) {
    if (g.terms[k].name == "base_ang_vel") ang = static_cast<int>(k);
    if (g.terms[k].name == "joint_pos") pos = static_cast<int>(k);
  }
  ASSERT_GE(ang, 0);
  ASSERT_GE(pos, 0);
  std::swap(teacher[ang], teacher[pos]);
  TrackingEnv env(shared, 1, 0);
  SlotBuffers s(shared->spec);
  const std::string err = ErrorOf([&] { env.Reset(s.slot); });
  EXPECT_NE(err.find("observation term 'base_ang_vel' of group 'teacher' wrote 29 values; its layout entry says 3"),
            std::string::npos)
      << err;
}

// Runs `steps` steps of random actions on `threads` threads and returns every buffer, concatenated.
std::vector<float> RunPool(int threads, int envs, int steps, uint64_t seed,
                           const std::vector<std::string>& overrides = {},
                           std::vector<double>* segment_state = nullptr) {
  auto shared = TestShared(overrides);
  auto pool = MakeTrackingPool(shared, envs, threads, seed);
  pool->Reset();
  std::mt19937_64 rng(99);
  std::vector<float> actions(static_cast<size_t>(envs) * 29);
  std::vector<float> all;
  const BatchView v = pool->view();
  for (int s = 0; s < steps; ++s) {
    for (float& a : actions) a = static_cast<float>(2 * Uniform01(rng) - 1);
    pool->Step(actions.data());
    if (s % 50 == 49 || s == steps - 1) {
      for (size_t g = 0; g < v.obs.size(); ++g) all.insert(all.end(), v.obs[g], v.obs[g] + envs * v.obs_dim[g]);
      all.insert(all.end(), v.reward, v.reward + envs);
      for (int i = 0; i < envs; ++i) all.push_back(v.terminated[i] + 2 * v.truncated[i]);
      all.insert(all.end(), v.info, v.info + envs * v.info_dim);
    }
  }
  if (segment_state) *segment_state = shared->motions->segments().state();
  return all;
}

TEST(EnvPool, SameSeedGivesBitwiseIdenticalBatchesOn1To3Threads) {
  const std::vector<float> one = RunPool(1, 12, 500, 5);
  for (int threads : {2, 3}) {
    const std::vector<float> other = RunPool(threads, 12, 500, 5);
    ASSERT_EQ(one.size(), other.size());
    EXPECT_EQ(std::memcmp(one.data(), other.data(), one.size() * sizeof(float)), 0) << threads << " threads differ";
  }
  const std::vector<float> reseeded = RunPool(2, 12, 50, 6);
  const std::vector<float> first50 = RunPool(2, 12, 50, 5);
  EXPECT_NE(std::memcmp(reseeded.data(), first50.data(), first50.size() * sizeof(float)), 0);
}

// Segment-adaptive start times read the library's bins in parallel and update them in env order after each
// step, so the thread count changes nothing, and the falls of random actions do move the bins.
TEST(EnvPool, SegmentSamplingGivesTheSameBatchesOn1And3Threads) {
  const std::vector<std::string> segments = {"motion.segment_bin_s=0.5", "motion.segment_alpha=0.2"};
  std::vector<double> s1, s3;
  const std::vector<float> one = RunPool(1, 12, 400, 5, segments, &s1);
  const std::vector<float> three = RunPool(3, 12, 400, 5, segments, &s3);
  ASSERT_EQ(one.size(), three.size());
  EXPECT_EQ(std::memcmp(one.data(), three.data(), one.size() * sizeof(float)), 0);
  EXPECT_EQ(s1, s3);
  ASSERT_EQ(s1.size(), 12u);  // two 4 s clips: starts in [0, 3] s, 6 bins each
  double total = 0;
  for (double v : s1) total += v;
  EXPECT_GT(total, 0.0) << "random actions fall: some bin must hold failures";
  EXPECT_NE(std::memcmp(one.data(), RunPool(1, 12, 400, 5).data(), one.size() * sizeof(float)), 0)
      << "segment sampling changed no start time";
  EXPECT_NE(ErrorOf([] {
              TestTaskConfig({"motion.segment_bin_s=-1"});
            }).find("motion.segment_bin_s: expected seconds >= 0 (0 = uniform start times)"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { TestTaskConfig({"motion.segment_alpha=0"}); }).find("motion.segment_alpha: expected a rate"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] {
              TestTaskConfig({"motion.first_frame_starts=1"});
            }).find("motion.first_frame_starts: expected a fraction in [0, 1)"),
            std::string::npos);
}

TEST(EnvPool, RandomActionsNeverPutNaNInAnyBuffer) {
  auto shared = TestShared();
  const int envs = 64, steps = 10000;  // 640k env-steps: many falls and resets
  auto pool = MakeTrackingPool(shared, envs, 2, 11);
  pool->Reset();
  std::mt19937_64 rng(1);
  std::vector<float> actions(static_cast<size_t>(envs) * 29);
  const BatchView v = pool->view();
  long resets = 0;
  for (int s = 0; s < steps; ++s) {
    // Large random actions: the robot flails, falls, and is reset often.
    for (float& a : actions) a = static_cast<float>(6 * Uniform01(rng) - 3);
    pool->Step(actions.data());
    for (size_t g = 0; g < v.obs.size(); ++g)
      for (int k = 0; k < envs * v.obs_dim[g]; ++k)
        ASSERT_TRUE(std::isfinite(v.obs[g][k])) << "group " << g << " step " << s;
    for (int i = 0; i < envs; ++i) {
      ASSERT_TRUE(std::isfinite(v.reward[i]));
      resets += v.terminated[i] || v.truncated[i];
    }
    for (int k = 0; k < envs * v.info_dim; ++k) ASSERT_TRUE(std::isfinite(v.info[k]));
  }
  EXPECT_GT(resets, envs) << "random actions should end many episodes";
}

// Resident memory of this process (MB), from /proc/self/status.
double ResidentMb() {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
}

// The memory budget of a pool: 1,024 envs with every DR term on (each env its own mjModel copy) stay within
// 2.5 MB of resident memory per env after stepping. Measured 1.74 MB per env (mjData 751 KB + mjModel copy
// 244 KB + the env's own buffers and allocator overhead; docs/reliability.md). The clips and the shared model
// are loaded before the first reading, so only the pool is counted.
TEST(EnvPool, AThousandEnvPoolStaysWithinItsMemoryBudget) {
  auto shared = TestShared();
  const int envs = 1024;
  const double before = ResidentMb();
  ASSERT_GT(before, 0) << "no /proc/self/status";
  auto pool = MakeTrackingPool(shared, envs, 2, 5);
  pool->Reset();
  std::vector<float> actions(static_cast<size_t>(envs) * 29, 0.1f);
  for (int s = 0; s < 20; ++s) pool->Step(actions.data());
  const double per_env = (ResidentMb() - before) / envs;
  EXPECT_LT(per_env, 2.5) << "MB per env";
  EXPECT_GT(per_env, 0.05) << "MB per env: the reading does not see the pool";
}

TEST(TrackingEnv, ObservationAfterAResetMatchesAFreshEnv) {
  auto shared = TestShared(kQuiet);
  TrackingEnv used(shared, 3, 0), fresh(shared, 3, 0);
  SlotBuffers a(shared->spec), b(shared->spec);
  used.Reset(a.slot);
  std::vector<float> act(29);
  std::mt19937_64 rng(4);
  for (int s = 0; s < 60; ++s) {
    for (float& x : act) x = static_cast<float>(2 * Uniform01(rng) - 1);
    used.Step(act.data(), a.slot);
  }
  // Make the used env end its episode inside Step (a huge root speed), starting clip 1 at 1.3 s next.
  used.QueueClip(1, 1.3);
  mjData* d = const_cast<mjData*>(used.data());
  d->qvel[0] = 50;
  used.Step(act.data(), a.slot);
  ASSERT_TRUE(a.terminated);
  fresh.QueueClip(1, 1.3);
  fresh.Reset(b.slot);
  ASSERT_EQ(used.clip(), 1);
  for (size_t g = 0; g < a.obs.size(); ++g)
    for (size_t k = 0; k < a.obs[g].size(); ++k)
      ASSERT_NEAR(a.obs[g][k], b.obs[g][k], 1e-5) << "group " << g << " index " << k;
}

// priv_root_offset: the reference root's x y relative to the robot's root, turned into the robot's heading
// frame, at every future step (the standing clip's root does not move, so every step reads the same root).
TEST(TrackingEnv, RootOffsetIsTheReferenceRootInTheRobotsHeadingFrame) {
  std::vector<std::string> o = kQuiet;
  o.push_back("observations.root_offset=true");
  auto shared = TestShared(o);
  const int at = shared->obs.layout.group("teacher").Offset("priv_root_offset");
  const int nf = static_cast<int>(shared->config.obs.future_steps.size());
  ASSERT_GE(at, 0);
  TrackingEnv env(shared, 3, 0);
  SlotBuffers b(shared->spec);
  env.QueueClip(0, 0.5);
  env.Reset(b.slot);
  std::vector<float> act(29);
  std::mt19937_64 rng(9);
  for (int s = 0; s < 25; ++s) {
    for (float& x : act) x = static_cast<float>(0.8 * (2 * Uniform01(rng) - 1));
    env.Step(act.data(), b.slot);
    ASSERT_FALSE(b.terminated);
  }
  const TrackedState& st = env.state();
  const double* ref = env.reference().root_pos;
  const double dx = ref[0] - st.root_pos[0], dy = ref[1] - st.root_pos[1], yaw = st.rpy[2];
  ASSERT_GT(std::hypot(dx, dy), 1e-3) << "the robot should have drifted under random actions";
  for (int f = 0; f < nf; ++f) {
    EXPECT_NEAR(b.obs[0][at + 2 * f], std::cos(yaw) * dx + std::sin(yaw) * dy, 1e-5) << "frame " << f;
    EXPECT_NEAR(b.obs[0][at + 2 * f + 1], -std::sin(yaw) * dx + std::cos(yaw) * dy, 1e-5) << "frame " << f;
  }
  // Off (TWIST's observation): no such term.
  EXPECT_EQ(TestShared(kQuiet)->obs.layout.group("teacher").Offset("priv_root_offset"), -1);
  EXPECT_EQ(TestShared(kQuiet)->obs.layout.group("teacher").dim, shared->obs.layout.group("teacher").dim - 2 * nf);
}

TEST(TrackingEnv, FixedJointsIgnoreTheirActions) {
  std::vector<std::string> o = kQuiet;
  o.push_back("task.fixed_joints=[\"left_wrist_roll_joint\", \"left_wrist_pitch_joint\", \"left_wrist_yaw_joint\"]");
  auto shared = TestShared(o);
  TrackingEnv env(shared, 1, 0);
  SlotBuffers s(shared->spec);
  env.QueueClip(0, 0.0);
  env.Reset(s.slot);
  std::vector<float> act(29, 0.f);
  act[19] = act[20] = act[21] = 5.f;  // left wrist: would be 2.5 rad off the default pose
  act[26] = 2.f;                      // right wrist roll: free, it moves
  for (int k = 0; k < 10; ++k) env.Step(act.data(), s.slot);
  const auto& pose = shared->config.robot.default_pose;
  for (int j : {19, 20, 21}) EXPECT_NEAR(env.state().q[j], pose[j], 0.05) << shared->config.robot.joint_names[j];
  EXPECT_GT(std::abs(env.state().q[26] - pose[26]), 0.3);
  EXPECT_EQ(env.state().action[19], 0.0) << "the fixed joint's action is dropped";
}

TEST(TrackingEnv, ResidualActionsPlayTheReferenceWithAZeroAction) {
  // Clip 1 raises joint 16 by 0.6 sin^2(0.05 f) rad over the default pose (0.6 rad at frame 30). A zero
  // residual action drives the robot exactly as the default-pose action that encodes the clip's next frame.
  // With task.action_lead_s the frame is taken that much later: 0.04 s is two control steps.
  std::vector<double> q[5];
  for (int run = 0; run < 5; ++run) {  // 0: default base, zero; 1: default base, the clip; 2: residual, zero;
                                       // 3: default base, the clip 2 frames on; 4: residual, zero, 0.04 s lead
    std::vector<std::string> o = kQuiet;
    if (run == 2 || run == 4) o.push_back("task.action_base=\"reference\"");
    if (run == 4) o.push_back("task.action_lead_s=0.04");
    auto shared = TestShared(o);
    TrackingEnv env(shared, 1, 0);
    SlotBuffers s(shared->spec);
    env.QueueClip(1, 0.0);
    env.Reset(s.slot);
    std::vector<float> act(29, 0.f);
    for (int k = 0; k < 30; ++k) {
      const double x = std::sin((k + 1 + (run == 3 ? 2 : 0)) * 0.05);
      if (run == 1 || run == 3) act[16] = static_cast<float>(0.6 * x * x / shared->config.robot.action_scale);
      env.Step(act.data(), s.slot);
      // The observed last action is the policy's, not the reference folded into the PD target.
      if (run == 2 || run == 4) {
        for (int j = 0; j < 29; ++j) ASSERT_EQ(env.state().action[j], 0.0) << j;
      }
    }
    q[run] = env.state().q;
    for (double& v : q[run]) v -= shared->config.robot.default_pose[&v - q[run].data()];
  }
  EXPECT_LT(std::abs(q[0][16]), 0.1) << "a zero action holds the default pose";
  EXPECT_GT(q[2][16], 0.3) << "a zero residual action follows the reference";
  for (int j = 0; j < 29; ++j) EXPECT_NEAR(q[2][j], q[1][j], 1e-4) << "joint " << j;
  for (int j = 0; j < 29; ++j) EXPECT_NEAR(q[4][j], q[3][j], 1e-4) << "joint " << j << " (lead)";
  EXPECT_GT(q[4][16] - q[2][16], 0.01) << "the lead moves the target ahead";
  // policy.json's action text names the frame the action is added to.
  const auto json = [](const std::vector<std::string>& o) {
    return TrackingTask(TestShared(o)).PolicyFields("teacher").action;
  };
  EXPECT_NE(json({"task.action_base=\"reference\"", "task.action_lead_s=0.04"}).find("0.04 s after the step's end"),
            std::string::npos);
  EXPECT_NE(json({"task.action_base=\"reference\""}).find("of the frame fed (the step's end)"), std::string::npos);
  EXPECT_NE(ErrorOf([] {
              TestTaskConfig({"task.action_base=\"ref\""});
            }).find("task.action_base: expected \"default\" or \"reference\", got \"ref\""),
            std::string::npos);
  EXPECT_NE(ErrorOf([] {
              TestTaskConfig({"task.action_lead_s=0.04"});
            }).find("task.action_lead_s: a lead needs action_base = \"reference\""),
            std::string::npos);
  EXPECT_NE(ErrorOf([] {
              TestTaskConfig({"task.action_base=\"reference\"", "task.action_lead_s=-0.1"});
            }).find("task.action_lead_s: expected seconds in [0, 1]"),
            std::string::npos);
}

TEST(TrackingEnv, PerfectTrackingAtResetScoresHigh) {
  auto shared = TestShared(kQuiet);
  TrackingEnv env(shared, 1, 0);
  SlotBuffers s(shared->spec);
  env.QueueClip(0, 0.0);
  env.Reset(s.slot);
  std::vector<float> zero(29, 0.f);  // the standing clip: the default pose is the reference
  env.Step(zero.data(), s.slot);
  const double dt = shared->config.robot.control_dt();
  // The five tracking terms sum to 4.4 x dt at best; one step from an exact start is close to it.
  EXPECT_GT(s.reward, 0.9 * 4.4 * dt);
  EXPECT_FALSE(s.terminated);
  // The soles' heights the feet_height term compares: both feet on the floor, as the reference's.
  ASSERT_EQ(env.state().foot_lowest_z.size(), 2u);
  for (double z : env.state().foot_lowest_z) EXPECT_LT(std::abs(z), 0.01);
}

TEST(DomainRandomization, SamplesStayInRangeAndChangeTheDynamics) {
  auto shared = TestShared();
  const DrConfig& c = shared->config.dr;
  std::mt19937_64 rng(8);
  for (int i = 0; i < 200; ++i) {
    const DrSample s = shared->randomizer->Sample(rng);
    EXPECT_GE(s.friction, c.friction.low);
    EXPECT_LE(s.friction, c.friction.high);
    EXPECT_GE(s.base_mass, -3.0);
    EXPECT_LE(s.base_mass, 3.0);
    for (double v : s.base_com) EXPECT_LE(std::abs(v), 0.1);
    for (double v : s.gravity) EXPECT_LE(std::abs(v), 0.1);
    for (double v : s.kp_scale) EXPECT_TRUE(v >= 0.75 && v <= 1.25);
    for (double v : s.strength) EXPECT_TRUE(v >= 0.8 && v <= 1.2);
    // The delay range in substeps of the robot's physics step (20-60 ms: 4-12 substeps at 5 ms).
    const double dt = shared->robot->config().timestep;
    EXPECT_GE(s.delay_substeps, std::lround(c.control_delay.low / dt));
    EXPECT_LE(s.delay_substeps, std::lround(c.control_delay.high / dt));
    EXPECT_GT(s.delay_substeps, 0);
  }
  // Applied to an env's own model: masses, CoM and gravity really change.
  TrackingEnv env(shared, 2, 0);
  SlotBuffers b(shared->spec);
  env.Reset(b.slot);
  const mjModel* nominal = shared->robot->model();
  ASSERT_NE(env.model(), nominal) << "DR on model fields needs an env-owned model copy";
  EXPECT_NEAR(env.model()->body_mass[1], nominal->body_mass[1] + env.dr().base_mass, 1e-12);
  EXPECT_NEAR(env.model()->opt.gravity[2], nominal->opt.gravity[2] + env.dr().gravity[2], 1e-12);
  EXPECT_NEAR(env.model()->body_mass[5], nominal->body_mass[5] * env.dr().link_mass, 1e-12);
  // Two envs from the same state with different DR samples diverge.
  auto quiet = TestShared(kQuiet);
  TrackingEnv a(quiet, 7, 0), e2(shared, 7, 0);
  SlotBuffers sa(quiet->spec), sb(shared->spec);
  a.QueueClip(0, 0.0);
  e2.QueueClip(0, 0.0);
  a.Reset(sa.slot);
  e2.Reset(sb.slot);
  std::vector<float> zero(29, 0.f);
  for (int s = 0; s < 25; ++s) {
    a.Step(zero.data(), sa.slot);
    e2.Step(zero.data(), sb.slot);
  }
  double diff = 0;
  for (int k = 0; k < 36; ++k) diff += std::abs(a.data()->qpos[k] - e2.data()->qpos[k]);
  EXPECT_GT(diff, 1e-3);
}

TEST(DomainRandomization, HandPushActsForItsWholeDurationAndSurvivesResets) {
  std::vector<std::string> o = kQuiet;
  o.push_back("domain_randomization.hand_push_interval.enabled=true");
  o.push_back("domain_randomization.hand_push_interval.range=[0.1, 0.1]");
  o.push_back("domain_randomization.hand_push_force.range=[20.0, 20.0]");
  o.push_back("domain_randomization.hand_push_duration.range=[1.0, 1.0]");
  auto pushed = TestShared(o);
  TrackingEnv env(pushed, 5, 0);
  SlotBuffers s(pushed->spec);
  env.QueueClip(0, 0.0);
  env.Reset(s.slot);
  std::vector<float> zero(29, 0.f);
  const int hand = pushed->randomizer->hand_bodies()[0];
  int active_steps = 0, first = -1;
  bool ended = false;
  for (int step = 0; step < 120 && !ended; ++step) {
    if (step == first + 20 && first >= 0) {
      env.QueueClip(1, 0.5);
      env.Reset(s.slot);  // a reset in the middle of a push
      const double* f = env.data()->xfrc_applied + 6 * hand;
      EXPECT_NEAR(std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]), 20.0, 1e-9) << "push lost on reset";
    }
    env.Step(zero.data(), s.slot);
    if (s.info[pushed->info_hand_push] > 0) {
      if (first < 0) first = step;
      ++active_steps;
      const double* f = env.data()->xfrc_applied + 6 * hand;
      EXPECT_NEAR(std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]), 20.0, 1e-9);
    } else if (first >= 0) {
      ended = true;  // count the first push only
    }
  }
  // 1 s at 50 Hz: the force acts during exactly 50 steps, the reset in between included.
  EXPECT_EQ(active_steps, 50);
  // And it moves the arm: compare with an unpushed env from the same state.
  auto quiet = TestShared(kQuiet);
  TrackingEnv a(pushed, 6, 0), b(quiet, 6, 0);
  SlotBuffers sa(pushed->spec), sb(quiet->spec);
  a.QueueClip(0, 0.0);
  b.QueueClip(0, 0.0);
  a.Reset(sa.slot);
  b.Reset(sb.slot);
  for (int step = 0; step < 30; ++step) {
    a.Step(zero.data(), sa.slot);
    b.Step(zero.data(), sb.slot);
  }
  double diff = 0;
  for (int k = 22; k < 29; ++k) diff += std::abs(a.data()->qpos[k] - b.data()->qpos[k]);  // left arm joints
  EXPECT_GT(diff, 1e-3) << "a 20 N push on the hand must move the arm";
}

TEST(TrackingEnv, PhysicsBlowUpResetsTheEnvAndIsCounted) {
  auto shared = TestShared(kQuiet);
  TrackingEnv env(shared, 1, 0);
  SlotBuffers s(shared->spec);
  env.Reset(s.slot);
  mjData* d = const_cast<mjData*>(env.data());
  d->qvel[10] = std::nan("");
  std::vector<float> zero(29, 0.f);
  env.Step(zero.data(), s.slot);
  EXPECT_TRUE(s.terminated);
  EXPECT_EQ(s.info[shared->episode.physics_reset], 1.f);
  EXPECT_EQ(s.info[shared->episode.first_failure + shared->episode.physics_reason()], 1.f);
  EXPECT_EQ(env.physics_resets(), 1);
  for (const auto& o : s.obs)
    for (float v : o) ASSERT_TRUE(std::isfinite(v));
  env.Step(zero.data(), s.slot);
  EXPECT_FALSE(s.terminated);
}

TEST(TrackingEnv, EpisodeInfoCarriesTermSumsAndReason) {
  auto shared = TestShared(kQuiet);
  TrackingEnv env(shared, 1, 0);
  SlotBuffers s(shared->spec);
  env.QueueClip(0, 3.5);  // 0.5 s before the end of a 4 s clip
  env.Reset(s.slot);
  std::vector<float> zero(29, 0.f);
  int steps = 0;
  do {
    env.Step(zero.data(), s.slot);
    ++steps;
  } while (!s.truncated && !s.terminated && steps < 100);
  EXPECT_TRUE(s.truncated) << "the end of the clip is a time-out";
  EXPECT_FALSE(s.terminated);
  EXPECT_EQ(s.info[shared->episode.done], 1.f);
  EXPECT_EQ(s.info[shared->episode.length], static_cast<float>(steps));
  EXPECT_NEAR(s.info[shared->info_progress], 1.0, 1e-6);
  EXPECT_GT(s.info[shared->episode.first_reward + RewardTermIndex("key_body")], 0.f);
}

// [rewards] weights terms by name; a term of weight 0 is not computed and adds nothing; the step reward is
// the weighted sum of the terms x control dt.
TEST(TrackingEnv, RewardTermsAreWeightedByNameAndZeroWeightsSkipped) {
  auto run = [](const std::vector<std::string>& overrides) {
    std::vector<std::string> o = kQuiet;
    o.insert(o.end(), overrides.begin(), overrides.end());
    auto shared = TestShared(o);
    TrackingEnv env(shared, 1, 0);
    SlotBuffers s(shared->spec);
    env.QueueClip(1, 3.5);
    env.Reset(s.slot);
    std::vector<float> zero(29, 0.f);
    double total = 0;
    do {
      env.Step(zero.data(), s.slot);
      total += s.reward;
    } while (!s.truncated && !s.terminated);
    std::vector<float> sums(s.info.begin() + shared->episode.first_reward,
                            s.info.begin() + shared->episode.first_reward + RewardTable().size());
    return std::make_pair(total, sums);
  };
  const auto [base_total, base] = run({});
  const int key = RewardTermIndex("key_body"), pose = RewardTermIndex("joint_pos");
  const auto [no_key_total, no_key] = run({"rewards.key_body=0.0", "rewards.joint_pos=1.2"});
  EXPECT_EQ(no_key[key], 0.f) << "a zero weight adds nothing";
  EXPECT_GT(base[key], 0.f);
  EXPECT_NEAR(no_key[pose], 2 * base[pose], 1e-4 * std::abs(base[pose])) << "joint_pos weighted 1.2 instead of 0.6";
  double sum = 0;
  for (float v : no_key) sum += v;
  EXPECT_NEAR(no_key_total, sum, 1e-4) << "the episode's return is the sum of its weighted terms";
  EXPECT_NEAR(no_key_total, base_total - base[key] + base[pose], 1e-4);
}

TEST(EnvPool, SaveAndLoadStateContinuesExactly) { EXPECT_TRUE(ResumesExactly({})); }

// Like the trainer's resume: a fresh pool, reset, then the saved state loaded; many envs and episodes with
// every DR term and push, random actions. The restored model and physics state equal the saved ones, and
// every buffer is compared at every step after the load. (mj_forward's quaternion renormalisation on load
// once broke this in the last bit, which training amplified within two iterations.)
TEST(EnvPool, ResumedPoolMatchesStepByStepOverManyEpisodes) {
  const int envs = 32, before = 160, after = 240;
  auto actions_at = [&](int step) {
    std::mt19937_64 rng(1000 + step);
    std::vector<float> a(static_cast<size_t>(envs) * 29);
    for (float& x : a) x = static_cast<float>(2 * Uniform01(rng) - 1);
    return a;
  };
  // With segment-adaptive start times, whose bins are part of the resumed state like the difficulty.
  const std::vector<std::string> segments = {"motion.segment_bin_s=0.5"};
  auto shared = TestShared(segments);
  auto pool = MakeTrackingPool(shared, envs, 2, 21);
  pool->Reset();
  for (int s = 0; s < before; ++s) pool->Step(actions_at(s).data());
  const std::string state = pool->SaveState();
  const std::vector<double> difficulty = shared->motions->difficulty();
  const std::vector<double> bins = shared->motions->segments().state();
  auto shared2 = TestShared(segments);
  auto pool2 = MakeTrackingPool(shared2, envs, 2, 999);
  pool2->Reset();
  pool2->LoadState(state);
  shared2->motions->set_difficulty(difficulty);
  shared2->motions->segments().set_state(bins);
  for (int i = 0; i < envs; ++i) {
    const auto& e1 = static_cast<const TrackingEnv&>(pool->env(i));
    const auto& e2 = static_cast<const TrackingEnv&>(pool2->env(i));
    const mjModel *m1 = e1.model(), *m2 = e2.model();
    const mjData *d1 = e1.data(), *d2 = e2.data();
    auto same = [&](const char* what, const double* x, const double* y, int n) {
      for (int k = 0; k < n; ++k) EXPECT_EQ(x[k], y[k]) << "env " << i << " " << what << "[" << k << "]";
    };
    same("body_mass", m1->body_mass, m2->body_mass, m1->nbody);
    same("body_inertia", m1->body_inertia, m2->body_inertia, 3 * m1->nbody);
    same("body_ipos", m1->body_ipos, m2->body_ipos, 3 * m1->nbody);
    same("geom_friction", m1->geom_friction, m2->geom_friction, 3 * m1->ngeom);
    same("ctrlrange", m1->actuator_ctrlrange, m2->actuator_ctrlrange, 2 * m1->nu);
    same("gravity", m1->opt.gravity, m2->opt.gravity, 3);
    same("dof_damping", m1->dof_damping, m2->dof_damping, m1->nv);
    same("body_subtreemass", m1->body_subtreemass, m2->body_subtreemass, m1->nbody);
    same("dof_invweight0", m1->dof_invweight0, m2->dof_invweight0, m1->nv);
    same("body_invweight0", m1->body_invweight0, m2->body_invweight0, 2 * m1->nbody);
    same("qpos", d1->qpos, d2->qpos, m1->nq);
    same("qvel", d1->qvel, d2->qvel, m1->nv);
    same("qacc_warmstart", d1->qacc_warmstart, d2->qacc_warmstart, m1->nv);
    same("ctrl", d1->ctrl, d2->ctrl, m1->nu);
    same("qfrc_applied", d1->qfrc_applied, d2->qfrc_applied, m1->nv);
    same("xfrc_applied", d1->xfrc_applied, d2->xfrc_applied, 6 * m1->nbody);
  }
  const BatchView a = pool->view(), b = pool2->view();
  for (int s = before; s < before + after; ++s) {
    const auto act = actions_at(s);
    pool->Step(act.data());
    pool2->Step(act.data());
    for (size_t g = 0; g < a.obs.size(); ++g)
      for (int i = 0; i < envs * a.obs_dim[g]; ++i)
        ASSERT_EQ(a.obs[g][i], b.obs[g][i])
            << "step " << s << " group " << g << " env " << i / a.obs_dim[g] << " index " << i % a.obs_dim[g];
    for (int i = 0; i < envs; ++i) ASSERT_EQ(a.reward[i], b.reward[i]) << "step " << s << " env " << i;
  }
}

}  // namespace
}  // namespace mimicpool
