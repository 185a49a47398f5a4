#include "envs/render/offscreen_renderer.h"

#include <GL/osmesa.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "envs/common/error.h"

namespace mimicpool {

struct OffscreenRenderer::Gl {
  OSMesaContext context = nullptr;
  std::vector<unsigned char> buffer;  // OSMesa's default framebuffer (MuJoCo draws into its own FBO)
  void MakeCurrent(int w, int h) {
    if (!OSMesaMakeCurrent(context, buffer.data(), GL_UNSIGNED_BYTE, w, h))
      throw Error("render: OSMesaMakeCurrent failed for a " + std::to_string(w) + "x" + std::to_string(h) + " buffer");
  }
};

OffscreenRenderer::OffscreenRenderer(const mjModel* model, const RenderOptions& options)
    : options_(options), gl_(std::make_unique<Gl>()) {
  const int w = options.width, h = options.height;
  if (w < 16 || h < 16 || w > 8192 || h > 8192)
    throw Error("render: image size " + std::to_string(w) + "x" + std::to_string(h) + " outside 16..8192");
  InstallMujocoHandlers();
  // MuJoCo's offscreen buffer is sized by <visual><global offwidth offheight> (default 640x480): set on a copy.
  model_ = CopyModel(model);
  model_->vis.global.offwidth = w;
  model_->vis.global.offheight = h;
  model_->vis.quality.offsamples = options.samples;
  model_->vis.quality.shadowsize = options.shadow_size > 0 ? options.shadow_size : 2 * std::max(w, h);
  robot_ = MakeData(model_.get());
  ghost_ = MakeData(model_.get());

  gl_->context = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
  if (!gl_->context)
    throw Error(
        "render: cannot create an OSMesa (software OpenGL) context; install libosmesa6 (scripts/install_deps.sh)");
  gl_->buffer.resize(static_cast<size_t>(w) * h * 4);
  gl_->MakeCurrent(w, h);

  mjv_defaultScene(&scene_);
  mjv_defaultCamera(&camera_);
  mjv_defaultOption(&vis_);
  mjr_defaultContext(&context_);
  // Fonts scaled to the image: the overlay stays legible at 320x240 and does not dominate 1920x1080.
  const int font = h <= 300 ? mjFONTSCALE_100 : h <= 720 ? mjFONTSCALE_150 : mjFONTSCALE_200;
  std::string error;
  mjModel* m = model_.get();
  mjvScene* scn = &scene_;
  mjrContext* con = &context_;
  const int maxgeom = 2 * m->ngeom + 200;  // robot + ghost + decor
  const bool ok = Guarded(
      [&] {
        mjv_makeScene(m, scn, maxgeom);
        mjr_makeContext(m, con, font);
        mjr_setBuffer(mjFB_OFFSCREEN, con);
      },
      &error);
  if (!ok) {
    mjv_freeScene(&scene_);
    mjr_freeContext(&context_);
    OSMesaDestroyContext(gl_->context);
    throw Error("render: MuJoCo cannot make its OpenGL context at " + std::to_string(w) + "x" + std::to_string(h) +
                ": " + error);
  }
  if (context_.currentBuffer != mjFB_OFFSCREEN || context_.offWidth != w || context_.offHeight != h) {
    mjv_freeScene(&scene_);
    mjr_freeContext(&context_);
    OSMesaDestroyContext(gl_->context);
    throw Error("render: MuJoCo's offscreen buffer is " + std::to_string(context_.offWidth) + "x" +
                std::to_string(context_.offHeight) + ", not the requested " + std::to_string(w) + "x" +
                std::to_string(h));
  }
  camera_.type = mjCAMERA_FREE;
  camera_.distance = options.camera.distance;
  camera_.azimuth = options.camera.azimuth;
  camera_.elevation = options.camera.elevation;
  pixels_.resize(static_cast<size_t>(w) * h * 3);
}

OffscreenRenderer::~OffscreenRenderer() {
  // MuJoCo frees GL objects of the context that is current.
  OSMesaMakeCurrent(gl_->context, gl_->buffer.data(), GL_UNSIGNED_BYTE, options_.width, options_.height);
  mjv_freeScene(&scene_);
  mjr_freeContext(&context_);
  OSMesaDestroyContext(gl_->context);
}

void OffscreenRenderer::UpdateCamera(const mjData* d, double time) {
  const int b = std::clamp(options_.camera.body, 0, model_->nbody - 1);
  const double* target = d->xpos + 3 * b;
  // Exponential smoothing in time (not per frame), so the camera moves the same at any frame rate.
  const double dt = time - last_time_;
  const double a = !have_lookat_ || dt < 0 || options_.camera.follow_tau <= 0
                       ? 1.0
                       : 1.0 - std::exp(-dt / options_.camera.follow_tau);
  for (int k = 0; k < 3; ++k) camera_.lookat[k] += a * (target[k] - camera_.lookat[k]);
  have_lookat_ = true;
  last_time_ = time;
}

void OffscreenRenderer::Render(const RenderFrame& frame, Image* out) {
  if (!frame.robot) throw Error("render: no state to draw");
  const int w = options_.width, h = options_.height;
  gl_->MakeCurrent(w, h);
  mjModel* m = model_.get();
  // A private copy: mjv_updateScene takes a non-const mjData, and the caller's state stays untouched.
  mj_copyData(robot_.get(), m, frame.robot);
  UpdateCamera(robot_.get(), frame.time);
  mjv_updateScene(m, robot_.get(), &vis_, nullptr, &camera_, mjCAT_ALL, &scene_);
  if (frame.ghost_qpos) {
    mjData* g = ghost_.get();
    std::memcpy(g->qpos, frame.ghost_qpos, sizeof(mjtNum) * m->nq);
    mj_kinematics(m, g);  // geom poses are all the scene needs
    const int first = scene_.ngeom;
    mjv_addGeoms(m, g, &vis_, nullptr, mjCAT_DYNAMIC, &scene_);
    for (int i = first; i < scene_.ngeom; ++i) {
      mjvGeom& geom = scene_.geoms[i];
      for (int k = 0; k < 4; ++k) geom.rgba[k] = options_.ghost_rgba[k];
      geom.transparent = 1;
      geom.reflectance = 0;
      geom.specular = 0.1f;
      // Decor: not selectable, not in segmentation images.
      geom.objtype = mjOBJ_UNKNOWN;
      geom.objid = -1;
      geom.category = mjCAT_DECOR;
      geom.segid = -1;
    }
  }
  const mjrRect viewport = {0, 0, w, h};
  mjr_render(viewport, &scene_, &context_);
  if (!frame.labels.empty() || !frame.values.empty())
    mjr_overlay(mjFONT_NORMAL, mjGRID_TOPLEFT, viewport, frame.labels.c_str(), frame.values.c_str(), &context_);
  if (!frame.caption.empty())
    mjr_overlay(mjFONT_NORMAL, mjGRID_BOTTOMLEFT, viewport, frame.caption.c_str(), "", &context_);
  if (!frame.alert.empty())  // the large font only where it fits beside the top-left overlay
    mjr_overlay(w >= 640 ? mjFONT_BIG : mjFONT_NORMAL, mjGRID_TOPRIGHT, viewport, frame.alert.c_str(), "", &context_);
  mjr_readPixels(pixels_.data(), nullptr, viewport, &context_);
  // OpenGL rows run bottom-up; images top-down.
  if (out->width != w || out->height != h) *out = Image(w, h);
  const size_t row = static_cast<size_t>(w) * 3;
  for (int y = 0; y < h; ++y) std::memcpy(out->pixel(0, y), pixels_.data() + (h - 1 - y) * row, row);
}

}  // namespace mimicpool
