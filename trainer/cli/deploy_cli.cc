#include "trainer/cli/deploy_cli.h"

#include <memory>

#include "trainer/deploy/bench_deploy.h"
#include "trainer/deploy/serve.h"

namespace mimicpool {

void AddDeployCommands(CLI::App& app, CLI::App& bench, Commands& commands) {
  auto s = std::make_shared<ServeOptions>();
  auto no_realtime = std::make_shared<bool>(false);
  auto no_align = std::make_shared<bool>(false);
  CLI::App* c = app.add_subcommand(
      "serve", "run an exported student on MuJoCo from a live reference stream (TWIST's Redis key) or a clip");
  c->add_option("--policy", s->policy, "exported student policy.pt (policy.json beside it)")->required();
  c->add_option("--robot", s->robot_config, "robot config to run on instead of the trained one (sim2sim)");
  c->add_option("--redis", s->redis, "HOST:PORT of the Redis server the reference stream is written to");
  c->add_option("--key", s->key_in, "Redis key of the reference (TWIST's 33 floats, or 8 + all joints)")
      ->capture_default_str();
  c->add_option("--publish-prefix", s->key_prefix,
                "published keys: state_<prefix> (JSON), targets_<prefix> (joint targets, rad), status_<prefix>")
      ->capture_default_str();
  c->add_option("--motions", s->motions, "play a clip of this dataset instead of a stream (with --clip)");
  c->add_option("--clip", s->clip, "clip name (file mode)");
  c->add_flag("--no-realtime", *no_realtime, "step as fast as possible instead of every 20 ms");
  c->add_option("--duration", s->duration_s, "s to run (0: until Ctrl-C, or the clip's end)")->capture_default_str();
  c->add_option("--hold", s->hold_s, "s a stopped stream's last frame is kept before the default pose")
      ->capture_default_str();
  c->add_flag("--no-yaw-align", *no_align, "take the stream's yaw as the robot's (default: heading from frame 1)");
  c->add_option("--trace", s->trace, "per-step CSV (status, joint and height error, policy time)");
  c->add_option("--summary", s->summary, "summary JSON");
  commands.push_back({c, [s, no_realtime, no_align] {
                        s->realtime = !*no_realtime;
                        s->align_yaw = !*no_align;
                        return Serve(*s);
                      }});

  auto st = std::make_shared<StreamOptions>();
  c = app.add_subcommand("stream", "publish a clip to Redis every 20 ms in TWIST's format (its high-level server)");
  c->add_option("--motions", st->motions, "dataset (.h5)")->required();
  c->add_option("--clip", st->clip, "clip name")->required();
  c->add_option("--redis", st->redis, "HOST:PORT")->required();
  c->add_option("--key", st->key, "Redis key")->capture_default_str();
  c->add_flag("--all-joints", st->all_joints, "8 + all 29 joints instead of TWIST's 33 values");
  c->add_flag("--loop", st->loop, "start the clip again at its end (until Ctrl-C)");
  c->add_option("--delay", st->start_delay_s, "s to wait before the first frame")->capture_default_str();
  commands.push_back({c, [st] { return Stream(*st); }});

  auto policy = std::make_shared<std::string>();
  auto steps = std::make_shared<int>(5000);
  c = bench.add_subcommand("deploy", "latency of the deployment runtime per control step, one thread");
  c->add_option("--policy", *policy, "exported student policy.pt")->required();
  c->add_option("--steps", *steps, "timed control steps")->capture_default_str();
  commands.push_back({c, [policy, steps] { return BenchDeploy(*policy, *steps); }});
}

}  // namespace mimicpool
