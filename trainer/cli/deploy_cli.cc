#include "trainer/cli/deploy_cli.h"

#include <memory>

#include "trainer/deploy/bench_deploy.h"
#include "trainer/deploy/serve.h"

namespace mimicpool {
namespace {

void AddServeCommand(CLI::App& app, Commands& commands) {
  auto s = std::make_shared<ServeOptions>();
  auto no_realtime = std::make_shared<bool>(false);
  auto no_align = std::make_shared<bool>(false);
  CLI::App* c = app.add_subcommand(
      "serve", "run an exported student on MuJoCo from a live reference stream (TWIST's Redis key) or a clip");
  c->add_option("--policy", s->policy, "exported student policy.pt (policy.json beside it)")->required();
  c->add_option("--robot", s->robot_config, "robot config to run on instead of the trained one (sim2sim)");
  c->add_option("--redis", s->redis, "HOST:PORT of the Redis server the reference stream is written to");
  c->add_option("--redis-auth-file", s->redis_auth_file,
                "file whose first line is the Redis PASSWORD or USER PASSWORD (else MIMICPOOL_REDIS_PASSWORD / "
                "MIMICPOOL_REDIS_USER or REDISCLI_AUTH from the environment; never on the command line)");
  c->add_option("--wire", s->wire,
                "the stack served: twist (reads action_mimic_g1: 33, 31 or 8 + all joints; publishes "
                "state_body_g1) or twist2 (reads action_body_<robot> (35) with t_action, hands and neck; "
                "publishes state_body_<robot>, state_hand_*, state_neck_*, t_state, motion_start/exit_signal)")
      ->capture_default_str();
  c->add_option("--key", s->key_in, "Redis key of the reference (default: the wire's)");
  c->add_option("--twist2-robot", s->twist2_robot, "the suffix of TWIST2's keys")->capture_default_str();
  c->add_option("--publish-prefix", s->key_prefix,
                "published keys: state_<prefix> (JSON), targets_<prefix> (joint targets, rad), status_<prefix>")
      ->capture_default_str();
  c->add_option("--motions", s->motions, "play a clip of this dataset instead of a stream (with --clip)");
  c->add_option("--clip", s->clip, "clip name (file mode)");
  c->add_flag("--no-realtime", *no_realtime, "step as fast as possible instead of every 20 ms");
  c->add_option("--duration", s->duration_s, "s to run (0: until Ctrl-C, or the clip's end)")->capture_default_str();
  c->add_option("--hold", s->hold_s,
                "s without an acceptable frame (key missing, bad or refused values, server lost, or a TWIST2 "
                "t_action that stopped) before the default pose")
      ->capture_default_str();
  c->add_option("--unchanged-timeout", s->unchanged_timeout_s,
                "s an unchanged value stands as a held pose before the default pose (0: for as long as it stands, "
                "as TWIST's publishers hold a pose by resending it)")
      ->capture_default_str();
  c->add_flag("--no-yaw-align", *no_align, "take the stream's yaw as the robot's (default: heading from frame 1)");
  c->add_option("--joint-margin", s->joint_margin, "rad a reference joint may lie outside the robot's range")
      ->capture_default_str();
  c->add_option("--max-joint-speed", s->max_joint_speed,
                "rad/s a reference joint may move between two frames; a faster jump is refused (0: no check)")
      ->capture_default_str();
  c->add_option("--max-target-step", s->max_target_step,
                "rad a joint target may change per control step (0: no bound)")
      ->capture_default_str();
  c->add_option("--trace", s->trace, "per-step CSV (status, joint and height error, policy and step time)");
  c->add_option("--summary", s->summary, "summary JSON");
  c->add_option("--fall-height", s->fall.height_m, "m: the root going below this is a fall (counted in the summary)")
      ->capture_default_str();
  c->add_option("--fall-tilt", s->fall.tilt_rad, "rad: the root tilting beyond this from the vertical is a fall too")
      ->capture_default_str();
  c->add_flag("--stand-up", s->fall.stand_up,
              "after a fall, stand the robot up in the default pose and go on (a teleoperation session's count)");
  commands.push_back({c, [s, no_realtime, no_align] {
                        s->realtime = !*no_realtime;
                        s->align_yaw = !*no_align;
                        return Serve(*s);
                      }});
}

void AddStreamCommand(CLI::App& app, Commands& commands) {
  auto st = std::make_shared<StreamOptions>();
  auto all_joints = std::make_shared<bool>(false);
  CLI::App* c = app.add_subcommand(
      "stream", "publish a clip to Redis every 20 ms, one step ahead, as TWIST's or TWIST2's high level does");
  c->add_option("--motions", st->motions, "dataset (.h5)")->required();
  c->add_option("--clip", st->clip, "clip name")->required();
  c->add_option("--redis", st->redis, "HOST:PORT")->required();
  c->add_option("--redis-auth-file", st->redis_auth_file, "Redis credentials (as serve's)");
  c->add_option("--format", st->form,
                "twist (33 values), twist-no-wrist-roll (31), twist2 (35, with t_action) or full (8 + all joints)")
      ->capture_default_str();
  c->add_option("--key", st->key, "Redis key (default: the format's)");
  c->add_option("--twist2-robot", st->twist2_robot, "the suffix of TWIST2's keys")->capture_default_str();
  c->add_flag("--all-joints", *all_joints, "the same as --format full");
  c->add_flag("--loop", st->loop, "start the clip again at its end (until Ctrl-C)");
  c->add_option("--frames", st->frames, "publish at most this many frames (0: all)")->capture_default_str();
  c->add_option("--delay", st->start_delay_s, "s to wait before the first frame")->capture_default_str();
  c->add_flag("--wait-start-signal", st->wait_start_signal,
              "publish once motion_start_signal is 1, stop when motion_exit_signal is 1 (TWIST2's gating)");
  commands.push_back({c, [st, all_joints] {
                        if (*all_joints) st->form = "full";
                        return Stream(*st);
                      }});
}

void AddBenchDeployCommand(CLI::App& bench, Commands& commands) {
  auto policy = std::make_shared<std::string>();
  auto steps = std::make_shared<int>(5000);
  CLI::App* c = bench.add_subcommand("deploy", "latency of the deployment runtime per control step, one thread");
  c->add_option("--policy", *policy, "exported student policy.pt")->required();
  c->add_option("--steps", *steps, "timed control steps")->capture_default_str();
  commands.push_back({c, [policy, steps] { return BenchDeploy(*policy, *steps); }});
}

}  // namespace

void AddDeployCommands(CLI::App& app, CLI::App& bench, Commands& commands) {
  AddServeCommand(app, commands);
  AddStreamCommand(app, commands);
  AddBenchDeployCommand(bench, commands);
}

}  // namespace mimicpool
