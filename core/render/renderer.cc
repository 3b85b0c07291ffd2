#include "core/render/renderer.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/common/log.h"
#include "core/sim/robot.h"

namespace aro {

const char* RenderQualityName(RenderQuality quality) {
  return quality == RenderQuality::kFull ? "full" : "fast";
}

Result<RenderQuality> ParseRenderQuality(const std::string& name) {
  if (name == "fast") return RenderQuality::kFast;
  if (name == "full") return RenderQuality::kFull;
  return MakeError("unknown quality '" + name + "' (fast, full)");
}

namespace {

// about 4x the robot's radius around its root (the model's own extent
// counts the floor), so the whole body stays in view as it moves; also the
// root subtree's centre of mass at qpos0, for the camera's height
double DefaultDistance(const mjModel* m, int root, double* com_z) {
  if (root < 1 || root >= m->nbody) return std::clamp(1.5 * m->stat.extent, 1.5, 15.0);
  DataPtr d(mj_makeData(m));
  mj_forward(m, d.get());
  *com_z = d->subtree_com[3 * root + 2];
  double radius = 0;
  for (int g = 0; g < m->ngeom; ++g) {
    // geoms of the root's subtree
    int b = m->geom_bodyid[g];
    while (b > root) b = m->body_parentid[b];
    if (b != root) continue;
    double dist = 0;
    for (int i = 0; i < 3; ++i) {
      double delta = d->geom_xpos[3 * g + i] - d->subtree_com[3 * root + i];
      dist += delta * delta;
    }
    radius = std::max(radius, std::sqrt(dist) + m->geom_rbound[g]);
  }
  if (radius <= 0) radius = 0.5 * m->stat.extent;
  return std::clamp(4.0 * radius, 2.5, 15.0);
}

// One texture period of a plane's 2D material along its local axis `k`, in
// metres: mjr_render maps s = texrepeat / size * x / 2 over the plane's own
// coordinates (texuniform: texrepeat * x / 2), so the pattern repeats every
// 2 size / texrepeat (2 / texrepeat). Without a repeat: the grid spacing, or 1 m.
double TexturePeriod(const mjvGeom& plane, int k) {
  double repeat = plane.texrepeat[k];
  if (plane.texid >= 0 && repeat > 0) {
    return plane.texuniform ? 2.0 / repeat : 2.0 * plane.size[k] / repeat;
  }
  return plane.size[2] > 0 ? plane.size[2] : 1.0;
}

}  // namespace

void KeepFloorUnderCamera(const double lookat[3], mjvScene* scene) {
  for (int i = 0; i < scene->ngeom; ++i) {
    mjvGeom& g = scene->geoms[i];
    if (g.type != mjGEOM_PLANE || g.objtype != mjOBJ_GEOM) continue;
    // a horizontal plane only (its normal, the matrix's third column, points
    // up); walls and slopes stay where the model put them
    if (g.mat[8] < 0.999f) continue;
    for (int k = 0; k < 2; ++k) {
      // the plane's local axis k is the matrix's column k
      const double axis[3] = {g.mat[k], g.mat[3 + k], g.mat[6 + k]};
      double along = 0;
      for (int j = 0; j < 3; ++j) along += (lookat[j] - g.pos[j]) * axis[j];
      const double period = TexturePeriod(g, k);
      const double shift = std::round(along / period) * period;
      for (int j = 0; j < 3; ++j) g.pos[j] = static_cast<float>(g.pos[j] + shift * axis[j]);
    }
  }
}

Result<std::unique_ptr<Renderer>> Renderer::Create(const mjModel* model,
                                                   const RenderOptions& options) {
  if (model == nullptr) return MakeError("render: no model");
  if (options.width < 16 || options.height < 16 || options.width > 8192 ||
      options.height > 8192) {
    return MakeError("render: size must be between 16 and 8192 pixels");
  }
  std::unique_ptr<Renderer> r(new Renderer());
  r->options_ = options;
  r->width_ = options.width;
  r->height_ = options.height;

  auto context = GlContext::Create(options.gl, options.width, options.height);
  if (!context.ok()) return MakeError(context.error());
  r->context_ = std::move(context).value();
  if (Status s = r->context_->PrepareMujocoLoader(); !s.ok()) return MakeError(s.error());
  spdlog::info("render: GL context {}", r->context_->Describe());

  // the offscreen buffer's size and samples come from the model's visual
  // settings, read by mjr_makeContext
  r->model_ = mj_copyModel(nullptr, model);
  if (r->model_ == nullptr) return MakeError("render: cannot copy the model");
  mjModel* m = r->model_;
  m->vis.global.offwidth = std::max(m->vis.global.offwidth, options.width);
  m->vis.global.offheight = std::max(m->vis.global.offheight, options.height);
  m->vis.quality.offsamples = options.quality == RenderQuality::kFull ? 4 : 0;
  if (options.quality == RenderQuality::kFull) {
    m->vis.quality.shadowsize = std::max(m->vis.quality.shadowsize, 2048);
  }

  mjv_defaultScene(&r->scene_);
  mjv_makeScene(m, &r->scene_, 2000);
  r->scene_made_ = true;
  mjv_defaultOption(&r->option_);
  mjr_defaultContext(&r->render_context_);
  mjr_makeContext(m, &r->render_context_, mjFONTSCALE_100);
  r->context_made_ = true;
  if (!r->render_context_.offFBO) return MakeError("render: MuJoCo made no offscreen buffer");
  mjr_setBuffer(mjFB_OFFSCREEN, &r->render_context_);
  if (r->render_context_.currentBuffer != mjFB_OFFSCREEN) {
    return MakeError("render: the offscreen buffer is not supported by this GL context");
  }
  if (r->render_context_.offWidth < options.width ||
      r->render_context_.offHeight < options.height) {
    return MakeError("render: offscreen buffer smaller than requested");
  }

  bool full = options.quality == RenderQuality::kFull;
  r->scene_.flags[mjRND_SHADOW] = full;
  r->scene_.flags[mjRND_REFLECTION] = full;
  r->scene_.flags[mjRND_SKYBOX] = 1;  // cheap next to shadows; fast mode keeps it

  // camera that follows the root body, seen from the side. MuJoCo's
  // tracking camera smooths its motion frame to frame, so a replayed or
  // subsampled video would lag differently; Render sets the look-at point
  // from the state instead: the root's x and y, a fixed height
  mjv_defaultCamera(&r->camera_);
  r->camera_.type = mjCAMERA_FREE;
  for (int i = 0; i < 3; ++i) r->camera_.lookat[i] = m->stat.center[i];
  r->track_body_ = options.track_body >= 1 && options.track_body < m->nbody ? options.track_body : -1;
  double com_z = r->camera_.lookat[2];
  double distance = DefaultDistance(m, r->track_body_, &com_z);
  r->track_height_ = com_z;
  r->camera_.distance = options.camera_distance > 0 ? options.camera_distance : distance;
  r->camera_.azimuth = options.camera_azimuth;
  r->camera_.elevation = options.camera_elevation;
  return r;
}

Renderer::~Renderer() {
  if (context_ != nullptr) (void)context_->MakeCurrent();
  if (context_made_) mjr_freeContext(&render_context_);
  if (scene_made_) mjv_freeScene(&scene_);
  if (model_ != nullptr) mj_deleteModel(model_);
}

Status Renderer::Render(mjData* data, const OverlayInfo* overlay, std::vector<uint8_t>* rgb) {
  if (data == nullptr || rgb == nullptr) return MakeError("render: null argument");
  if (Status s = context_->MakeCurrent(); !s.ok()) return s;
  mjrRect viewport = {0, 0, width_, height_};
  if (track_body_ > 0) {
    camera_.lookat[0] = data->subtree_com[3 * track_body_ + 0];
    camera_.lookat[1] = data->subtree_com[3 * track_body_ + 1];
    camera_.lookat[2] = track_height_;
  }
  mjv_updateScene(model_, data, &option_, nullptr, &camera_, mjCAT_ALL, &scene_);
  KeepFloorUnderCamera(camera_.lookat, &scene_);
  mjr_setBuffer(mjFB_OFFSCREEN, &render_context_);
  mjr_render(viewport, &scene_, &render_context_);

  if (overlay != nullptr && options_.overlay) {
    char titles[128], values[160];
    if (overlay->has_reward) {
      std::snprintf(titles, sizeof(titles), "step\ntime\nreward\nreturn");
      std::snprintf(values, sizeof(values), "%d\n%.2f s\n%.3f\n%.2f", overlay->step,
                    overlay->time, overlay->reward, overlay->total);
    } else {
      std::snprintf(titles, sizeof(titles), "step\ntime");
      std::snprintf(values, sizeof(values), "%d\n%.2f s", overlay->step, overlay->time);
    }
    mjr_overlay(mjFONT_NORMAL, mjGRID_TOPLEFT, viewport, titles, values, &render_context_);
    if (!options_.task.empty()) {
      mjr_overlay(mjFONT_NORMAL, mjGRID_BOTTOMLEFT, viewport, options_.task.c_str(), nullptr,
                  &render_context_);
    }
  }
  rgb->resize(static_cast<size_t>(width_) * height_ * 3);
  mjr_readPixels(rgb->data(), nullptr, viewport, &render_context_);
  return Status::Ok();
}

}  // namespace aro
