// The deployment side: the runtime reproduces the trainer's observations and actions frame by frame, TWIST's
// reference format, and the sim2sim robot comparison.
#include <gtest/gtest.h>
#include <torch/script.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "envs/common/checksum.h"
#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/core/env_pool.h"
#include "envs/robot/robot_compare.h"
#include "envs/tasks/tracking/tracking_env.h"
#include "motion_data/motion_library.h"
#include "test_util.h"
#include "trainer/deploy/policy_runtime.h"
#include "trainer/deploy/policy_spec.h"
#include "trainer/deploy/twist_mimic.h"
#include "trainer/torch/export.h"
#include "trainer/torch/policy.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::RunCommand;

class Deploy : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = ::mimicpool::testing::FreshSuiteDir("deploy");
    dataset_ = root_ + "/motions.h5";
    std::string out;
    ASSERT_EQ(RunCommand(std::string(MIMICPOOL_BINARY) + " motion synth --clips-per-kind 1 --out " + dataset_, &out), 0)
        << out;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }

  // The student smoke task in evaluation mode, and an untrained student exported from it (policy.pt + json).
  static std::shared_ptr<Task> ExportStudent(const std::string& pt, const std::vector<std::string>& overrides = {}) {
    Config cfg = Config::Load(ResolveDataPath("tests/testdata/student_smoke.toml"));
    cfg.ApplyOverride("motion.datasets=[\"" + dataset_ + "\"]");
    cfg.ApplyOverrides(overrides);
    TaskOptions to;
    to.evaluation = true;
    to.randomize = false;
    std::shared_ptr<Task> task = MakeTask(cfg, to);
    const EnvSpec& spec = task->spec();
    const int s = spec.GroupIndex("student"), t = spec.GroupIndex("teacher");
    NetworkConfig net;
    net.actor_hidden = {64, 32};
    net.critic_hidden = {16};
    torch::manual_seed(11);
    ActorCritic model(spec.obs_groups[s].dim, spec.obs_groups[t].dim, spec.action_dim, net);
    // A normaliser with non-trivial statistics, so that scaling mistakes show.
    model->actor_norm->Update(torch::randn({256, spec.obs_groups[s].dim}) * 0.5 + 0.1);
    std::ostringstream bytes;
    BuildPolicyModule(model).save(bytes);
    WriteTextAtomically(pt, bytes.str());
    WriteTextAtomically(
        fs::path(pt).replace_extension(".json").string(),
        PolicyJson(ExportedPolicySpec(*task, "student", 0, ActionStd(model), cfg.Dump(),
                                      ChecksumHex(bytes.str().data(), bytes.str().size()))));
    return task;
  }
  static std::string root_, dataset_;
};
std::string Deploy::root_, Deploy::dataset_;

// Plays clip 0 in the task with the exported module (the trainer's path) and, beside it, feeds the runtime
// the robot's measured state and the clip's next frame: observation rows and actions agree at every step.
void ExpectRuntimeReproducesTrainer(const std::shared_ptr<Task>& task, const std::string& pt, int max_steps) {
  torch::NoGradGuard ng;
  std::unique_ptr<PolicyRuntime> rt = PolicyRuntime::Load(pt);
  const PolicySpec spec = ReadPolicySpec(fs::path(pt).replace_extension(".json").string());
  std::vector<char> fixed(spec.joint_names.size(), 0);
  for (const std::string& f : spec.fixed_joints)
    fixed[std::find(spec.joint_names.begin(), spec.joint_names.end(), f) - spec.joint_names.begin()] = 1;
  torch::jit::Module module = torch::jit::load(pt);
  TaskPool tp = MakeTaskPool(task, 1, 1, 7);
  auto* env = dynamic_cast<TrackingEnv*>(tp.envs[0]);
  ASSERT_NE(env, nullptr);
  env->QueueClip(0, 0.0);
  tp.pool->Reset();
  const BatchView v = tp.pool->view();
  const int g = task->spec().GroupIndex("student");
  const int dim = v.obs_dim[g], nj = task->spec().action_dim;
  const double dt = task->robot().config().control_dt();
  const MotionLibrary& lib = *task->motions();
  MotionFrame mf = lib.MakeFrame();
  rt->Reset();
  int steps = 0;
  for (; steps < max_steps; ++steps) {
    const TrackedState& s = env->state();
    Proprioception p;
    std::copy(s.root_quat, s.root_quat + 4, p.root_quat);
    std::copy(s.ang_vel_b, s.ang_vel_b + 3, p.ang_vel_b);
    p.q = s.q;
    p.qd = s.qd;
    lib.Query(env->clip(), env->clip_time() + dt, &mf, kRoot | kJoints);
    ReferenceFrame ref;
    ToReferenceFrame(mf.root_pos, mf.root_quat, mf.root_lin_vel_w, mf.root_ang_vel_w, mf.joint_pos, &ref);
    rt->Act(p, ref);
    const float* row = v.obs[g];
    double worst = 0;
    int worst_i = 0;
    for (int i = 0; i < dim; ++i)
      if (std::abs(rt->observation()[i] - row[i]) > worst) {
        worst = std::abs(rt->observation()[i] - row[i]);
        worst_i = i;
      }
    ASSERT_LT(worst, 1e-5) << "step " << steps << ", observation index " << worst_i;
    const torch::Tensor a =
        module.forward({torch::from_blob(const_cast<float*>(row), {1, dim})}).toTensor().contiguous();
    for (int j = 0; j < nj; ++j) {
      // Fixed joints' actions are dropped.
      ASSERT_NEAR(rt->action()[j], fixed[j] ? 0.0 : std::clamp<double>(a.data_ptr<float>()[j], -10, 10), 1e-5)
          << "step " << steps << ", joint " << j;
      // The action is added to the default pose, or with residual actions to the reference frame fed.
      const double base =
          spec.action_base == "reference" && !fixed[j] ? ref.q[j] : task->robot().config().default_pose[j];
      ASSERT_NEAR(rt->targets()[j], base + task->robot().config().action_scale * rt->action()[j], 1e-12);
    }
    tp.pool->Step(a.data_ptr<float>());
    if (v.info[task->spec().InfoIndex("done")] != 0) break;
  }
  EXPECT_GE(steps, 5) << "the episode ended too early to compare the history";
}

TEST_F(Deploy, RuntimeReproducesTheTrainersObservationsAndActionsFrameByFrame) {
  const std::string pt = root_ + "/student.pt";
  const std::shared_ptr<Task> task = ExportStudent(pt);
  ExpectRuntimeReproducesTrainer(task, pt, 150);
}

TEST_F(Deploy, RuntimeWithResidualActionsAddsThemToTheReferenceAsTheTrainerDoes) {
  const std::string pt = root_ + "/student_residual.pt";
  const std::shared_ptr<Task> task =
      ExportStudent(pt, {"task.action_base=\"reference\"", "task.fixed_joints=[\"left_wrist_roll_joint\"]"});
  ASSERT_EQ(ReadPolicySpec(root_ + "/student_residual.json").action_base, "reference");
  ExpectRuntimeReproducesTrainer(task, pt, 150);
}

TEST_F(Deploy, RuntimeFollowsTheLayoutWithProjectedGravityAndAnotherHistory) {
  const std::string pt = root_ + "/student_gravity.pt";
  const std::shared_ptr<Task> task =
      ExportStudent(pt, {"observations.projected_gravity=true", "observations.history=3"});
  ExpectRuntimeReproducesTrainer(task, pt, 60);
}

// TWIST's yaw rate (the root frame's z): the trainer's observation and the runtime's agree, and policy.json says so.
TEST_F(Deploy, RuntimeFeedsTheRootFramesYawRateWhereThePolicyWasTrainedOnIt) {
  const std::string pt = root_ + "/student_yaw_root.pt";
  const std::shared_ptr<Task> task = ExportStudent(pt, {"observations.yaw_rate_frame=\"root\""});
  ASSERT_EQ(ReadPolicySpec(root_ + "/student_yaw_root.json").yaw_rate_frame, "root");
  ExpectRuntimeReproducesTrainer(task, pt, 100);
  ExportStudent(root_ + "/student_yaw_world.pt");
  EXPECT_EQ(ReadPolicySpec(root_ + "/student_yaw_world.json").yaw_rate_frame, "world");
  EXPECT_NE(ErrorOf([&] { ExportStudent(root_ + "/bad.pt", {"observations.yaw_rate_frame=\"body\""}); })
                .find("yaw_rate_frame: expected \"root\" or \"world\", got \"body\""),
            std::string::npos);
}

TEST_F(Deploy, RuntimeRefusesTeachersDamagedModulesAndBadInputs) {
  const std::string pt = root_ + "/refuse.pt";
  ExportStudent(pt);
  const std::string json = fs::path(pt).replace_extension(".json").string();
  std::unique_ptr<PolicyRuntime> rt = PolicyRuntime::Load(pt);
  Proprioception p;
  p.q.assign(rt->num_joints(), 0.0);
  p.qd.assign(rt->num_joints() - 1, 0.0);
  ReferenceFrame ref;
  ref.q.assign(rt->num_joints(), 0.0);
  EXPECT_NE(ErrorOf([&] { rt->Act(p, ref); }).find("proprioception qd: 28 values, the policy expects 29"),
            std::string::npos);
  p.qd.assign(rt->num_joints(), 0.0);
  ref.q[3] = NAN;
  EXPECT_NE(ErrorOf([&] { rt->Act(p, ref); }).find("reference q[3] is not finite"), std::string::npos);
  // A teacher's description: privileged terms cannot be fed.
  nlohmann::json j = nlohmann::json::parse(ReadText(json));
  j["observation"]["terms"][0]["name"] = "future_reference";
  const std::string teacher = root_ + "/teacher_like.pt";
  fs::copy_file(pt, teacher, fs::copy_options::overwrite_existing);
  WriteTextAtomically(root_ + "/teacher_like.json", j.dump());
  EXPECT_NE(ErrorOf([&] { PolicyRuntime::Load(teacher); }).find("'future_reference' of group 'student' is not one"),
            std::string::npos);
  // A lead on the action base (task.action_lead_s): the runtime has one frame per step and refuses it.
  nlohmann::json lead = nlohmann::json::parse(ReadText(json));
  lead["action_base"] = "reference";
  lead["action_lead_s"] = 0.04;
  const std::string led = root_ + "/led.pt";
  fs::copy_file(pt, led, fs::copy_options::overwrite_existing);
  WriteTextAtomically(root_ + "/led.json", lead.dump());
  EXPECT_NE(ErrorOf([&] { PolicyRuntime::Load(led); }).find("led.json: action_lead_s is 0.04 s:"), std::string::npos);
  // A module that is not the one described.
  std::string bytes = ReadText(pt);
  bytes[bytes.size() / 2] ^= 1;
  const std::string damaged = root_ + "/damaged.pt";
  WriteTextAtomically(damaged, bytes);
  fs::copy_file(json, root_ + "/damaged.json", fs::copy_options::overwrite_existing);
  EXPECT_NE(ErrorOf([&] { PolicyRuntime::Load(damaged); }).find("checksum differs"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { PolicyRuntime::Load(root_ + "/absent.pt"); }).find("absent.pt: no exported policy"),
            std::string::npos);
}

// The policies shipped in runs/pretrained load with this build and act: the student through the
// deployment runtime (what serve runs), the teacher as the TorchScript module its policy.json describes.
TEST(Pretrained, TheShippedPoliciesLoadAndAct) {
  torch::NoGradGuard ng;
  const std::string student = ResolveDataPath("runs/pretrained/bandai2_student/policy.pt");
  std::unique_ptr<PolicyRuntime> rt = PolicyRuntime::Load(student);
  const PolicySpec& spec = rt->spec();
  ASSERT_EQ(rt->num_joints(), 29);
  Proprioception p;
  p.q = spec.default_pose;
  p.qd.assign(29, 0.0);
  const double pos[3] = {0, 0, 0.78}, quat[4] = {1, 0, 0, 0}, zero[3] = {0, 0, 0};
  ReferenceFrame ref;
  ToReferenceFrame(pos, quat, zero, zero, spec.default_pose, &ref);
  rt->Reset();
  for (int k = 0; k < 5; ++k)
    for (double t : rt->Act(p, ref)) ASSERT_TRUE(std::isfinite(t));
  const std::string teacher = ResolveDataPath("runs/pretrained/bandai2_teacher/policy.pt");
  const PolicySpec ts = ReadPolicySpec(fs::path(teacher).replace_extension(".json").string());
  torch::jit::Module module = torch::jit::load(teacher);
  const at::Tensor out = module.forward({torch::zeros({1, ts.obs_dim})}).toTensor();
  ASSERT_EQ(out.size(1), 29);
  EXPECT_TRUE(torch::isfinite(out).all().item<bool>());
}

TEST(TwistMimic, ParsesFlatArraysAndNamesWhatIsWrong) {
  EXPECT_EQ(ParseMimicJson(" [1, -2.5e-1 ,3]\n", "k"), (std::vector<double>{1, -0.25, 3}));
  EXPECT_TRUE(ParseMimicJson("[]", "k").empty());
  const std::pair<const char*, const char*> bad[] = {
      {"", "expected a JSON array"},
      {"{\"a\": 1}", "expected a JSON array"},
      {"[1, 2", "expected ',' or ']' after value 1"},
      {"[1, NaN]", "value 1 is NaN"},
      {"[Infinity]", "value 0 is Infinity"},
      {"[1e999]", "out of range"},
      {"[1, \"2\"]", "expected a number (value 1)"},
      {"[1] x", "unexpected text after the array"},
      {"[1,,2]", "expected a number (value 1)"},
  };
  for (const auto& [text, expected] : bad)
    EXPECT_NE(ErrorOf([&] { ParseMimicJson(text, "redis key action_mimic_g1"); }).find(expected), std::string::npos)
        << text << ": " << ErrorOf([&] { ParseMimicJson(text, "redis key action_mimic_g1"); });
  std::string many = "[0";
  for (int i = 0; i < 1100; ++i) many += ",0";
  EXPECT_NE(ErrorOf([&] { ParseMimicJson(many + "]", "k"); }).find("more than 1024"), std::string::npos);
}

TEST(RobotCompare, PrintsWhatDiffersAndRefusesOtherJoints) {
  const RobotConfig rc = LoadRobotConfig(kDefaultRobotConfig);
  const std::shared_ptr<const Robot> a = Robot::Load(rc);
  RobotConfig changed = rc;
  changed.kp[3] = 99;
  changed.torque_limit[0] = 60;
  const RobotComparison c = CompareRobots(*a, *Robot::Load(changed));
  EXPECT_TRUE(c.mismatches.empty());
  const std::string text = c.Text("a.xml", "b.toml");
  EXPECT_NE(text.find("kp (N m/rad): left_knee_joint 150 -> 99"), std::string::npos) << text;
  EXPECT_NE(text.find("torque limit (N m): left_hip_pitch_joint 88 -> 60"), std::string::npos) << text;
  EXPECT_NE(text.find("armature (kg m^2): same"), std::string::npos) << text;
  RobotConfig swapped = rc;
  std::swap(swapped.joint_names[0], swapped.joint_names[6]);  // left and right hip pitch: same gains
  const RobotComparison s = CompareRobots(*a, *Robot::Load(swapped));
  ASSERT_EQ(s.mismatches.size(), 1u);
  EXPECT_NE(ErrorOf([&] { CheckRobotsCompatible(s, "p.pt", "other.toml"); })
                .find("p.pt cannot run on other.toml: joint 0 is 'left_hip_pitch_joint' for the policy, "
                      "'right_hip_pitch_joint' on the robot"),
            std::string::npos);
  // Another physics step at the same control rate is fine (printed); another control rate is refused.
  RobotConfig finer = rc;
  finer.timestep = 0.005;
  finer.decimation = 4;
  const RobotComparison f = CompareRobots(*a, *Robot::Load(finer));
  EXPECT_TRUE(f.mismatches.empty());
  EXPECT_NE(f.Text("a", "b").find("physics substeps per control step: 2 -> 4"), std::string::npos) << f.Text("a", "b");
  RobotConfig slower = rc;
  slower.decimation = 3;
  const RobotComparison w = CompareRobots(*a, *Robot::Load(slower));
  ASSERT_EQ(w.mismatches.size(), 1u);
  EXPECT_NE(w.mismatches[0].find("the policy acts every 0.02 s, the robot's physics every 0.03 s"), std::string::npos)
      << w.mismatches[0];
}

}  // namespace
}  // namespace mimicpool
