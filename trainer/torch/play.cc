// `mimicpool play`: one clip played exactly as `mimicpool eval` plays it (the policy's training task in
// evaluation mode, deterministic actions, H2O's failure criterion), then drawn offscreen: the robot, the
// reference as a translucent ghost, a following camera and a text overlay, as an MP4 and/or a contact sheet.
//
// Two passes: the rollout records the robot's and the reference's poses per control step (a few hundred KB),
// then the frames are rendered from the record. So the sheet's frames can be spread over what was actually
// played (a clip that fails ends early) and the rollout's physics never waits on the renderer. The same
// record gives --trace, a CSV per control step (where the robot is against the reference, and its soles), to
// read off when and how a clip's tracking goes wrong.
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <vector>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/mujoco/quat.h"
#include "envs/render/image_io.h"
#include "envs/render/offscreen_renderer.h"
#include "envs/render/video_writer.h"
#include "envs/tasks/h2o_metrics.h"
#include "motion_data/clip_lookup.h"
#include "motion_data/motion_library.h"
#include "trainer/torch/clip_player.h"
#include "trainer/torch/eval_commands.h"
#include "trainer/trainer.h"

namespace mimicpool {
namespace {

double Seconds() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// What the rollout leaves for the renderer: per drawn control step, the robot's and the reference's qpos.
struct Rollout {
  int nq = 0;
  std::vector<double> robot_qpos, ref_qpos;  // frames x nq (no reference: a command task)
  std::vector<double> body_error_m;          // per frame: mean body-position error (world frame)
  std::vector<std::string> overlay;          // command tasks, per frame: the overlay's values
  ClipMetrics metrics;
  double fell_s = -1;  // command tasks: when an episode ended by failure (s), else -1
  int frames() const { return nq ? static_cast<int>(robot_qpos.size() / nq) : 0; }
};

// Command-following tasks (amo): `seconds` of the evaluation env under its own commands. The overlay shows
// the command and the errors the task reports (its eval/ infos); a fall ends the rollout.
Rollout PlayCommands(torch::jit::Module& module, const std::string& group, const std::shared_ptr<Task>& task,
                     double seconds) {
  torch::NoGradGuard ng;
  const EnvSpec& spec = task->spec();
  const int g = spec.GroupIndex(group);
  if (g < 0) throw Error("the policy reads observation group '" + group + "', which the task does not have");
  const int commands = task->layout().group(group).Offset("commands");
  const int done = spec.InfoIndex("done"), time_out = spec.InfoIndex("time_out"),
            e_h = spec.InfoIndex("eval/e_height_m"), e_p = spec.InfoIndex("eval/e_pitch_rad"),
            e_v = spec.InfoIndex("eval/e_vel_mps");
  if (commands < 0 || e_h < 0 || e_p < 0 || e_v < 0)
    throw Error("the " + task->name() + " task has no commands and errors to show (commands, eval/e_height_m, ...)");
  TaskPool tp = MakeTaskPool(task, 1, 1, 12345);
  TaskEnv* env = tp.envs[0];
  const BatchView v = tp.pool->view();
  const mjModel* m = env->model();
  if (!m || !env->data()) throw Error("the " + task->name() + " task's envs expose no simulation to draw");
  Rollout r;
  r.nq = m->nq;
  const double dt = task->robot().config().control_dt();
  const int steps = static_cast<int>(std::lround(seconds / dt));
  Progress progress("play: rollout", steps, "steps");
  tp.pool->Reset();
  std::string errors = "-";
  for (int step = 0; step < steps; ++step) {
    const mjData* d = env->data();
    r.robot_qpos.insert(r.robot_qpos.end(), d->qpos, d->qpos + m->nq);
    const float* c = v.obs[g] + commands;  // vx vy wz roll pitch yaw height (scale 1)
    char text[256];
    std::snprintf(text, sizeof text, "%.2f / %.0f s\nv %.2f %.2f m/s, wz %.2f\nh %.2f m\nr %.2f p %.2f y %.2f rad\n%s",
                  step * dt, seconds, c[0], c[1], c[2], c[6], c[3], c[4], c[5], errors.c_str());
    r.overlay.push_back(text);
    const torch::Tensor obs = torch::from_blob(const_cast<float*>(v.obs[g]), {1, v.obs_dim[g]});
    const torch::Tensor actions = module.forward({obs}).toTensor().contiguous();
    if (actions.dim() != 2 || actions.size(1) != spec.action_dim)
      throw Error("the policy gives " + std::to_string(actions.size(-1)) + " actions, the task expects " +
                  std::to_string(spec.action_dim));
    tp.pool->Step(actions.data_ptr<float>());
    progress.Update(step + 1);
    std::snprintf(text, sizeof text, "E_h %.0f mm, E_p %.2f rad, E_v %.2f m/s", 1000 * v.info[e_h], v.info[e_p],
                  v.info[e_v]);
    errors = text;
    if (v.info[done] != 0 && v.info[time_out] == 0) {
      r.fell_s = (step + 1) * dt;
      break;
    }
  }
  progress.Finish();
  return r;
}

// Plays `clip` on one env as PlayClips (clip_player.cc) does, recording every state between steps. The state
// of the step that ends the clip is not recorded: the env has already started its next episode by then.
Rollout PlayAndRecord(torch::jit::Module& module, const std::string& group, const std::shared_ptr<Task>& task,
                      int clip) {
  torch::NoGradGuard ng;
  const EnvSpec& spec = task->spec();
  const int g = spec.GroupIndex(group);
  if (g < 0) throw Error("the policy reads observation group '" + group + "', which the task does not have");
  const int info_done = spec.InfoIndex("done"), info_error = spec.InfoIndex("step/body_error_m"),
            info_eval0 = spec.InfoIndex(std::string("eval/") + EvalSums::kNames[0]);
  if (info_eval0 < 0) throw Error("the " + task->name() + " task does not report H2O metrics (info eval/...)");
  TaskPool tp = MakeTaskPool(task, 1, 1, 12345);  // PlayClips' seed: with DR off the result is eval's
  TaskEnv* env = tp.envs[0];
  EnvPool* pool = tp.pool.get();
  const BatchView v = pool->view();
  const mjModel* m = env->model();
  if (!m || !env->data()) throw Error("the " + task->name() + " task's envs expose no simulation to draw");
  Rollout r;
  r.nq = m->nq;
  std::vector<double> ref;
  const int total = task->motions()->info(clip).num_frames;
  Progress progress("play: rollout", total, "steps");
  env->QueueClip(clip, 0.0);
  pool->Reset();
  float error = 0;  // the first frame starts on the reference
  for (int step = 0;; ++step) {
    const mjData* d = env->data();
    r.robot_qpos.insert(r.robot_qpos.end(), d->qpos, d->qpos + m->nq);
    if (!env->ReferenceQpos(&ref)) throw Error("the " + task->name() + " task plays no reference to draw");
    r.ref_qpos.insert(r.ref_qpos.end(), ref.begin(), ref.end());
    r.body_error_m.push_back(error);
    const torch::Tensor obs = torch::from_blob(const_cast<float*>(v.obs[g]), {1, v.obs_dim[g]});
    const torch::Tensor actions = module.forward({obs}).toTensor().contiguous();
    if (actions.dim() != 2 || actions.size(1) != spec.action_dim)
      throw Error("the policy gives " + std::to_string(actions.size(-1)) + " actions, the task expects " +
                  std::to_string(spec.action_dim));
    pool->Step(actions.data_ptr<float>());
    progress.Update(step + 1);
    if (v.info[info_done] != 0) {
      r.metrics = SummarizeClip(EvalSums::Read(v.info + info_eval0), task->robot().config().control_dt());
      break;
    }
    error = info_error >= 0 ? v.info[info_error] : 0.f;
  }
  progress.Finish();
  return r;
}

std::string Format(const char* fmt, double a, double b = 0) {
  char buf[128];
  std::snprintf(buf, sizeof buf, fmt, a, b);
  return buf;
}

// --trace: one row per recorded control step. For clips, the mean body-position error H2O's criterion reads
// (m; 0 on the first frame, which starts on the reference). Root position (m) and yaw (rad, from MuJoCo's
// w-first quaternion) of the robot and, for clips, of the reference; the reference's lead over the robot in the
// reference's heading frame (forward, left; m: positive forward = the robot is behind); each foot's lowest
// collision point (m above the floor). Heights come from mj_kinematics of the recorded qpos.
std::string TraceCsv(const Rollout& r, const Robot& robot, double dt) {
  const mjModel* m = robot.model();
  const bool clips = !r.ref_qpos.empty();
  std::vector<std::string> feet;
  for (int b : robot.feet()) feet.push_back(mj_id2name(m, mjOBJ_BODY, b) ? mj_id2name(m, mjOBJ_BODY, b) : "foot");
  std::string csv = clips ? "time_s,body_error_m" : "time_s";
  csv += ",robot_x_m,robot_y_m,robot_z_m,robot_yaw_rad";
  if (clips) csv += ",ref_x_m,ref_y_m,ref_z_m,ref_yaw_rad,lag_forward_m,lag_left_m";
  for (const std::string& f : feet) csv += ",robot_sole_z_m:" + f;
  if (clips)
    for (const std::string& f : feet) csv += ",ref_sole_z_m:" + f;
  csv += "\n";
  DataPtr d = MakeData(m);
  char cell[64];
  auto put = [&](double v) {
    std::snprintf(cell, sizeof cell, ",%.4f", v);
    csv += cell;
  };
  // Root (m) and yaw of one recorded qpos; returns the yaw.
  auto pose = [&](const double* qpos) {
    double rpy[3];
    quat::ToRollPitchYaw(qpos + 3, rpy);
    for (int k = 0; k < 3; ++k) put(qpos[k]);
    put(rpy[2]);
    return rpy[2];
  };
  auto soles = [&](const double* qpos) {
    std::copy_n(qpos, m->nq, d->qpos);
    mj_kinematics(m, d.get());
    for (size_t f = 0; f < feet.size(); ++f) put(robot.FootLowestZ(d.get(), static_cast<int>(f)));
  };
  for (int f = 0; f < r.frames(); ++f) {
    const double* robot_q = r.robot_qpos.data() + static_cast<size_t>(f) * r.nq;
    const double* ref_q = clips ? r.ref_qpos.data() + static_cast<size_t>(f) * r.nq : nullptr;
    std::snprintf(cell, sizeof cell, "%.4f", f * dt);
    csv += cell;
    if (clips) put(r.body_error_m[f]);
    pose(robot_q);
    if (clips) {
      const double yaw = pose(ref_q), dx = ref_q[0] - robot_q[0], dy = ref_q[1] - robot_q[1];
      put(dx * std::cos(yaw) + dy * std::sin(yaw));
      put(-dx * std::sin(yaw) + dy * std::cos(yaw));
    }
    soles(robot_q);
    if (clips) soles(ref_q);
    csv += "\n";
  }
  return csv;
}

// Options that cannot work together, found before the policy is loaded.
void CheckPlayOptions(const PlayOptions& o) {
  if (o.video.empty() && o.sheet.empty() && o.trace.empty())
    throw Error("play: nothing to write; give --video OUT.mp4, --sheet OUT.png and/or --trace OUT.csv");
  if (o.frames < 0 || (o.frames > 0 && o.sheet.empty()))
    throw Error("play: --frames N needs --sheet OUT.png (N > 0 frames of the clip tiled into one image)");
  if (!(o.fps > 0)) throw Error("play --fps: must be positive, got " + std::to_string(o.fps));
  if (!(o.seconds > 0)) throw Error("play --seconds: must be positive, got " + std::to_string(o.seconds));
}

// Clip tasks: --clip (its index in *clip). Command tasks: a stand-in that names the rollout in the overlay.
ClipInfo PlayedClip(const PlayOptions& o, const Task& task, bool clips, int* clip) {
  ClipInfo info;
  if (clips) {
    std::string files;
    for (const std::string& f : o.motions) files += (files.empty() ? "" : ", ") + f;
    *clip = FindClipByName(*task.motions(), o.clip, "play --clip '" + o.clip + "'", files);
    info = task.motions()->info(*clip);
  } else {
    info.name = task.name() + " commands";
    info.split = "evaluation ranges";
    info.duration = o.seconds;
  }
  return info;
}

// Null when nothing is drawn (a trace alone).
std::unique_ptr<OffscreenRenderer> MakeRenderer(const PlayOptions& o, const Robot& robot) {
  if (o.video.empty() && o.sheet.empty()) return nullptr;
  RenderOptions ro;
  ro.width = o.width;
  ro.height = o.height;
  ro.camera.distance = o.distance;
  ro.camera.azimuth = o.azimuth;
  ro.camera.elevation = o.elevation;
  ro.camera.body = robot.root_body();
  return std::make_unique<OffscreenRenderer>(robot.model(), ro);
}

// The rollout; its errors name the policy.
Rollout Record(const PlayOptions& o, PlayablePolicy& policy, const std::shared_ptr<Task>& task, bool clips,
               int clip) {
  Rollout r;
  try {
    r = clips ? PlayAndRecord(policy.module, policy.group, task, clip)
              : PlayCommands(policy.module, policy.group, task, o.seconds);
  } catch (const Error& e) {
    throw Error(o.policy + ": " + e.what());
  }
  return r;
}

// The video draws every stride-th control step: the frame rate the control rate allows nearest to --fps.
struct VideoRate {
  int stride = 1;
  double fps = 0;
};

VideoRate ChooseVideoRate(double wanted_fps, double dt) {
  const int rate = static_cast<int>(std::lround(1.0 / dt));
  const int stride = std::max(1, static_cast<int>(std::lround(rate / wanted_fps)));
  const double fps = static_cast<double>(rate) / stride;
  if (std::abs(fps - wanted_fps) > 1e-6)
    std::fprintf(stderr, "play: --fps %g is not the control rate (%d Hz) over a whole number; using %g\n", wanted_fps,
                 rate, fps);
  return VideoRate{stride, fps};
}

struct Shot {
  int frame;   // index into the rollout
  bool alert;  // show the failure
};

// Draws one shot into an image.
using DrawShot = std::function<void(const Shot&, Image*)>;

// After a failure, the last state is held for a second under the alert.
std::vector<Shot> VideoShots(const Rollout& r, int stride, double fps, bool failed) {
  std::vector<Shot> shots;
  for (int f = 0; f < r.frames(); f += stride) shots.push_back({f, false});
  if (failed)
    for (int k = 0; k < static_cast<int>(std::ceil(fps)); ++k) shots.push_back({r.frames() - 1, true});
  return shots;
}

// `count` frames spread evenly from the first recorded to the last; the last shows a failure.
std::vector<Shot> SheetShots(const Rollout& r, int count, bool failed) {
  std::vector<Shot> shots;
  for (int i = 0; i < count; ++i) {
    const int f = count == 1 ? 0 : static_cast<int>(std::lround(i * (r.frames() - 1.0) / (count - 1)));
    shots.push_back({f, failed && i == count - 1});
  }
  return shots;
}

// Time spent drawing and encoding, for the closing lines.
struct DrawStats {
  double render_s = 0;  // in the renderer
  long video_frames = 0;
  double encoder_wait_s = 0, encoder_cpu_s = 0;
};

void WriteVideo(const PlayOptions& o, double fps, const std::vector<Shot>& shots, const DrawShot& draw,
                DrawStats* stats) {
  Image frame;
  VideoOptions vo;
  vo.width = o.width;
  vo.height = o.height;
  vo.fps = fps;
  VideoWriter video(o.video, vo);
  Progress progress("play: render + encode", static_cast<int64_t>(shots.size()), "frames");
  for (size_t i = 0; i < shots.size(); ++i) {
    const double t0 = Seconds();
    draw(shots[i], &frame);
    stats->render_s += Seconds() - t0;
    video.Write(frame);
    progress.Update(static_cast<int64_t>(i + 1));
  }
  video.Close();
  progress.Finish();
  stats->video_frames = video.frames();
  stats->encoder_wait_s = video.wait_seconds();
  stats->encoder_cpu_s = video.encoder_cpu_seconds();
}

void WriteSheet(const std::string& path, const std::vector<Shot>& shots, const DrawShot& draw, DrawStats* stats) {
  std::vector<Image> cells(shots.size());
  const double t0 = Seconds();
  for (size_t i = 0; i < shots.size(); ++i) draw(shots[i], &cells[i]);
  stats->render_s += Seconds() - t0;
  WritePng(path, ContactSheet(cells));
}

// What was played and how it went, what drawing and encoding cost, and where the outputs are.
void PrintSummary(const PlayOptions& o, const ClipInfo& info, const Rollout& r, double dt, bool clips, bool failed,
                  double rollout_s, long rendered, double draw_s, const DrawStats& stats, double fps,
                  int sheet_frames) {
  const ClipMetrics& cm = r.metrics;
  std::printf("play %s: %d steps (%.2f s of %.2f s) in %.1f s; ", info.name.c_str(), r.frames(), r.frames() * dt,
              clips ? info.duration : o.seconds, rollout_s);
  if (!clips)
    std::printf(failed ? "fell at t=%.2f s\n" : "no fall\n", r.fell_s);
  else if (failed)
    std::printf("FAILED at t=%.2f s (mean body error %.0f mm), ", cm.fail_time_s, 1000 * cm.fail_error_m);
  else
    std::printf("success, ");
  if (clips) std::printf("E_mpjpe %.1f mm, E_g-mpjpe %.1f mm\n", cm.e_mpjpe_mm, cm.e_g_mpjpe_mm);
  if (rendered > 0)
    std::printf("rendered %ld frames at %dx%d in %.1f s (%.1f frames/s)", rendered, o.width, o.height, draw_s,
                stats.render_s > 0 ? rendered / stats.render_s : 0.0);
  if (stats.video_frames > 0)
    std::printf("; encoded %ld frames at %g fps: ffmpeg %.1f CPU s (%.1f frames/s per CPU s), %.1f s waited on",
                stats.video_frames, fps, stats.encoder_cpu_s,
                stats.encoder_cpu_s > 0 ? stats.video_frames / stats.encoder_cpu_s : 0.0, stats.encoder_wait_s);
  if (rendered > 0) std::printf("\n");
  if (!o.video.empty()) std::printf("video: %s\n", o.video.c_str());
  if (!o.sheet.empty()) std::printf("contact sheet: %s (%d frames)\n", o.sheet.c_str(), sheet_frames);
  if (!o.trace.empty()) std::printf("trace: %s (%d steps)\n", o.trace.c_str(), r.frames());
}

}  // namespace

int Play(const PlayOptions& o) {
  CheckPlayOptions(o);
  torch::set_num_threads(1);  // one env, batch 1: more threads only add synchronisation
  PlayablePolicy policy = LoadPlayablePolicy(o.policy);
  const bool clips = TaskPlaysClips(Config::FromString(policy.config_text, policy.source));
  if (clips && o.motions.empty()) throw Error("play: --motions is required (the policy's task plays reference clips)");
  if (clips && o.clip.empty()) throw Error("play: --clip is required (the policy's task plays reference clips)");
  const std::shared_ptr<Task> task = clips ? EvalTask(policy.config_text, policy.source, o.motions,
                                                      std::vector<std::string>{}, o.dr, {}, o.robot_config)
                                           : CommandEvalTask(policy, o.motions, o.dr, o.robot_config);
  int clip = -1;
  const ClipInfo info = PlayedClip(o, *task, clips, &clip);
  const double dt = task->robot().config().control_dt();

  // The renderer first: a missing OSMesa or a bad size fails before the rollout. A trace alone draws nothing.
  const std::unique_ptr<OffscreenRenderer> renderer = MakeRenderer(o, task->robot());

  const double t_rollout = Seconds();
  const Rollout r = Record(o, policy, task, clips, clip);
  const double rollout_s = Seconds() - t_rollout;
  if (!o.trace.empty()) WriteTextAtomically(o.trace, TraceCsv(r, task->robot(), dt));
  const ClipMetrics& cm = r.metrics;
  const bool failed = clips ? !cm.success : r.fell_s >= 0;
  const std::string failed_text =
      failed ? (clips ? Format("FAILED at t=%.2f s", cm.fail_time_s) : Format("FELL at t=%.2f s", r.fell_s)) : "";

  const VideoRate video = ChooseVideoRate(o.fps, dt);
  const std::vector<Shot> video_shots =
      o.video.empty() ? std::vector<Shot>{} : VideoShots(r, video.stride, video.fps, failed);
  const int sheet_frames = o.sheet.empty() ? 0 : (o.frames > 0 ? o.frames : 6);
  const std::vector<Shot> sheet_shots = SheetShots(r, sheet_frames, failed);

  DataPtr state = MakeData(task->robot().model());
  const mjModel* m = task->robot().model();
  const std::string dr_text = o.dr ? "on" : "off";
  const DrawShot draw = [&](const Shot& s, Image* out) {
    std::copy_n(r.robot_qpos.begin() + static_cast<size_t>(s.frame) * r.nq, r.nq, state->qpos);
    mj_forward(m, state.get());
    RenderFrame f(state.get(), clips ? r.ref_qpos.data() + static_cast<size_t>(s.frame) * r.nq : nullptr, s.frame * dt);
    // Corners only, so that small images keep the robot clear.
    if (clips) {
      f.labels = "time\nerror";
      f.values = Format("%.2f / %.2f s", s.frame * dt, info.duration) + "\n" +
                 Format("%.0f mm", 1000 * r.body_error_m[s.frame]);
    } else {
      f.labels = "time\ncommand\n\n\nerror";
      f.values = r.overlay[s.frame];
    }
    f.caption = info.name + " (" + info.split + "), DR " + dr_text;
    f.alert = s.alert ? failed_text : "";
    renderer->Render(f, out);
  };

  DrawStats stats;
  const double t_draw = Seconds();
  if (!video_shots.empty()) WriteVideo(o, video.fps, video_shots, draw, &stats);
  if (!sheet_shots.empty()) WriteSheet(o.sheet, sheet_shots, draw, &stats);
  const double draw_s = Seconds() - t_draw;

  const long rendered = stats.video_frames + static_cast<long>(sheet_shots.size());
  PrintSummary(o, info, r, dt, clips, failed, rollout_s, rendered, draw_s, stats, video.fps, sheet_frames);
  return 0;
}

}  // namespace mimicpool
