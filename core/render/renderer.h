// Offscreen MuJoCo renderer: MuJoCo's own visualization (mjv_updateScene,
// mjr_render) into an offscreen framebuffer, with a camera that tracks the
// robot's root body, the model's floor (kept under the robot), sky and
// lights, optional overlay text, and two quality presets.
//
// Threads: a Renderer owns a GL context; create, use and destroy it on one
// thread. Separate Renderers may live on separate threads.
#ifndef ARO_CORE_RENDER_RENDERER_H_
#define ARO_CORE_RENDER_RENDERER_H_

#include <mujoco/mujoco.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/render/gl_context.h"

namespace aro {

// full: 4x multisampling, shadows, reflections (8-10 fps on llvmpipe);
// fast: none of them (the loop's default)
enum class RenderQuality { kFast, kFull };
const char* RenderQualityName(RenderQuality quality);
Result<RenderQuality> ParseRenderQuality(const std::string& name);

struct RenderOptions {
  // scene
  int width = 640;  // even: yuv420p video needs even sizes
  int height = 480;
  GlBackend gl = GlBackend::kAuto;
  RenderQuality quality = RenderQuality::kFast;
  int track_body = 1;           // camera follows this body (1: the root); 0: fixed
  double camera_distance = 0;   // 0: from the model's extent
  double camera_azimuth = 90;   // degrees; 90 looks along +y (side view)
  double camera_elevation = -15;
  bool overlay = true;          // step, time, reward, task text
  std::string task;             // task sentence shown in the overlay

  // video (RenderEpisodeVideo)
  double fps = 0;               // 0: the control rate 1/dt, frames dropped above max_fps
  double max_fps = 60;
  int crf = 23;                 // x264 constant rate factor: 18 fine .. 30 small
  std::string codec = "auto";   // auto (libx264, else mpeg4), libx264, mpeg4

  // keyframe strip (RenderEpisodeVideo)
  int keyframes = 6;
  int keyframe_width = 160;
  int keyframe_height = 120;
};

// what the overlay shows for one frame
struct OverlayInfo {
  int step = 0;
  double time = 0;
  bool has_reward = false;
  double reward = 0;
  double total = 0;  // return so far
};

// Moves each horizontal plane of `scene` (MuJoCo's visual copy, never the
// model) by whole texture periods so that it lies centred under `lookat`:
// the ground pattern stays fixed in the world while a fast robot never runs
// off the model's finite floor (HalfCheetah's 40 m plane lasts ~14 s at
// 2.9 m/s). Physics, which treats planes as infinite, is untouched.
void KeepFloorUnderCamera(const double lookat[3], mjvScene* scene);

class Renderer {
 public:
  // Creates the GL context (options.gl) and MuJoCo's scene and render
  // context for `model` (copied, so the caller keeps ownership).
  static Result<std::unique_ptr<Renderer>> Create(const mjModel* model,
                                                  const RenderOptions& options);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Renders the state in `data` (positions must be current: call mj_forward
  // first). `rgb` receives width*height*3 bytes in GL order, bottom row
  // first. `overlay` may be null.
  Status Render(mjData* data, const OverlayInfo* overlay, std::vector<uint8_t>* rgb);

  int width() const { return width_; }
  int height() const { return height_; }
  const GlContext& context() const { return *context_; }
  const mjModel* model() const { return model_; }
  // the camera used by the next Render (the workbench orbits and zooms it)
  mjvCamera& camera() { return camera_; }

 private:
  Renderer() = default;
  std::unique_ptr<GlContext> context_;
  mjModel* model_ = nullptr;  // own copy, offscreen size and samples set
  RenderOptions options_;
  int width_ = 0, height_ = 0;
  int track_body_ = -1;       // camera follows this body's subtree (x, y)
  double track_height_ = 0;   // look-at height: the subtree's com at qpos0
  mjvScene scene_;
  mjvCamera camera_;
  mjvOption option_;
  mjrContext render_context_;
  bool scene_made_ = false;
  bool context_made_ = false;
};

}  // namespace aro

#endif  // ARO_CORE_RENDER_RENDERER_H_
