#include "ui/rollout_renderer.h"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <memory>

#include "core/render/renderer.h"
#include "core/sim/robot.h"

namespace aro {

RolloutRenderer::RolloutRenderer() {
  thread_ = std::thread([this] { Main(); });
}

RolloutRenderer::~RolloutRenderer() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void RolloutRenderer::Request(RolloutRequest request) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    request_ = std::move(request);
    has_request_ = true;
  }
  wake_.notify_all();
}

bool RolloutRenderer::TakeFrame(RolloutFrame* frame) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!has_frame_) return false;
  std::swap(*frame, frame_);
  has_frame_ = false;
  return true;
}

std::string RolloutRenderer::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return status_;
}

void RolloutRenderer::Main() {
  // all GL and MuJoCo state lives on this thread
  std::unique_ptr<Renderer> renderer;
  mjModel* model = nullptr;
  mjData* data = nullptr;
  std::string robot;
  int width = 0, height = 0;
  double base_distance = 0;
  auto set_status = [this](const std::string& s) {
    std::lock_guard<std::mutex> lock(mutex_);
    status_ = s;
  };
  while (true) {
    RolloutRequest req;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [this] { return stop_ || has_request_; });
      if (stop_) break;
      req = std::move(request_);
      has_request_ = false;
    }
    if (req.robot != robot || req.width != width || req.height != height || renderer == nullptr) {
      renderer.reset();
      if (data != nullptr) mj_deleteData(data);
      if (model != nullptr) mj_deleteModel(model);
      data = nullptr;
      model = nullptr;
      robot = req.robot;
      width = req.width;
      height = req.height;
      auto spec = FindRobot(robot);
      if (!spec.ok()) {
        set_status("cannot render: " + spec.error());
        continue;
      }
      auto loaded = LoadModel(spec->mjcf_path);
      if (!loaded.ok()) {
        set_status("cannot render: " + loaded.error());
        continue;
      }
      model = loaded->release();  // freed with data where this loop lets go
      data = mj_makeData(model);
      RenderOptions options;
      options.width = width;
      options.height = height;
      options.overlay = true;
      auto made = Renderer::Create(model, options);
      if (!made.ok()) {
        set_status("cannot render: " + made.error());
        continue;
      }
      renderer = std::move(made).value();
      base_distance = renderer->camera().distance;
      set_status("");
    }
    if (static_cast<int>(req.qpos.size()) != model->nq ||
        static_cast<int>(req.qvel.size()) != model->nv) {
      set_status("the episode does not match the robot model (nq/nv)");
      continue;
    }
    std::copy(req.qpos.begin(), req.qpos.end(), data->qpos);
    std::copy(req.qvel.begin(), req.qvel.end(), data->qvel);
    data->time = req.time;
    mj_forward(model, data);
    mjvCamera& camera = renderer->camera();
    camera.azimuth = req.azimuth;
    camera.elevation = req.elevation;
    camera.distance = base_distance * req.zoom;
    OverlayInfo overlay;
    overlay.step = req.state;
    overlay.time = req.time;
    overlay.has_reward = req.has_reward;
    overlay.reward = req.reward;
    overlay.total = req.total;
    RolloutFrame frame;
    frame.width = width;
    frame.height = height;
    frame.state = req.state;
    Status s = renderer->Render(data, &overlay, &frame.rgb);
    if (!s.ok()) {
      set_status("render failed: " + s.error());
      continue;
    }
    std::lock_guard<std::mutex> lock(mutex_);
    frame_ = std::move(frame);
    has_frame_ = true;
  }
  renderer.reset();
  if (data != nullptr) mj_deleteData(data);
  if (model != nullptr) mj_deleteModel(model);
}

}  // namespace aro
