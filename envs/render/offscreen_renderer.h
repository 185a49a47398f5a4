// Offscreen rendering of a MuJoCo model with MuJoCo's own renderer on an OSMesa (software OpenGL) context:
// no display, no GPU. Draws the robot's state, optionally a translucent "ghost" of a second pose of the same
// model (the reference motion), from a camera that follows a body, with a text overlay.
#pragma once

#include <mujoco/mujoco.h>

#include <memory>
#include <string>

#include "envs/mujoco/mj_util.h"
#include "envs/render/image_io.h"

namespace mimicpool {

struct CameraOptions {
  double distance = 3.0;    // m from the look-at point
  double azimuth = 135;     // deg; 135 looks at a robot facing +x from its front right
  double elevation = -15;   // deg; negative looks down
  double follow_tau = 0.3;  // s: time constant of the look-at point's smoothing towards the followed body
  int body = 1;             // the body followed (1: the robot's root under the world body)
};

struct RenderOptions {
  int width = 960, height = 540;
  CameraOptions camera;
  float ghost_rgba[4] = {0.25f, 0.6f, 1.0f, 0.3f};  // the ghost's tint and opacity
  int samples = 4;                                  // multisampling of the offscreen buffer
  // Shadow map side (pixels); 0: twice the image's larger side. MuJoCo's default (4096) costs most of a
  // software-rendered frame at small sizes.
  int shadow_size = 0;
};

// One frame to draw.
struct RenderFrame {
  explicit RenderFrame(const mjData* robot_state = nullptr, const double* ghost = nullptr, double t = 0)
      : robot(robot_state), ghost_qpos(ghost), time(t) {}
  const mjData* robot = nullptr;       // a state of the model the renderer was made for (read only)
  const double* ghost_qpos = nullptr;  // nq values: the ghost's pose; null draws no ghost
  double time = 0;                     // s: drives the camera smoothing (a time before the last resets it)
  std::string labels, values;          // top-left overlay, two columns, lines separated by '\n'
  std::string caption;                 // one line at the bottom left ("" for none)
  std::string alert;                   // large text at the top right ("" for none)
};

class OffscreenRenderer {
 public:
  // Copies `model` (its offscreen buffer is sized to the request). Throws Error when no OSMesa context can be
  // made or MuJoCo rejects the size.
  OffscreenRenderer(const mjModel* model, const RenderOptions& options);
  ~OffscreenRenderer();
  OffscreenRenderer(const OffscreenRenderer&) = delete;
  OffscreenRenderer& operator=(const OffscreenRenderer&) = delete;

  // Draws `frame` into `out` (resized to width x height, rows top to bottom).
  void Render(const RenderFrame& frame, Image* out);
  int width() const { return options_.width; }
  int height() const { return options_.height; }

 private:
  struct Gl;  // the OSMesa context and its colour buffer
  void UpdateCamera(const mjData* d, double time);

  RenderOptions options_;
  ModelPtr model_;
  DataPtr robot_, ghost_;
  std::unique_ptr<Gl> gl_;
  mjvScene scene_;
  mjvCamera camera_;
  mjvOption vis_;
  mjrContext context_;
  bool have_lookat_ = false;
  double last_time_ = 0;
  std::vector<unsigned char> pixels_;  // bottom-up rows from mjr_readPixels
};

}  // namespace mimicpool
