// RolloutRenderer: MuJoCo renders the Rollout panel's episode state on a
// job thread of its own, with core/render's offscreen Renderer (its own
// EGL or OSMesa context, so the GUI's GLFW context is never touched by
// mjr_*). The GUI thread posts the latest wanted state and camera, and takes
// finished frames to upload as a texture; a newer request replaces an older
// one that has not started, so a slow renderer drops frames instead of
// falling behind.
//
// Threading: Request, TakeFrame and status are for the GUI thread.
#ifndef ARO_UI_ROLLOUT_RENDERER_H_
#define ARO_UI_ROLLOUT_RENDERER_H_

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace aro {

struct RolloutRequest {
  std::string robot;  // registry name or MJCF path (RecordedEpisode.robot)
  std::vector<double> qpos, qvel;
  int state = 0;  // state index, echoed in the frame
  int width = 640, height = 480;
  double azimuth = 90, elevation = -15, zoom = 1;
  double time = 0, reward = 0, total = 0;
  bool has_reward = false;
};

struct RolloutFrame {
  int width = 0, height = 0;
  int state = -1;
  std::vector<uint8_t> rgb;  // GL order, bottom row first
};

class RolloutRenderer {
 public:
  RolloutRenderer();
  ~RolloutRenderer();
  RolloutRenderer(const RolloutRenderer&) = delete;
  RolloutRenderer& operator=(const RolloutRenderer&) = delete;

  void Request(RolloutRequest request);
  // true and the newest frame when one finished since the last call
  bool TakeFrame(RolloutFrame* frame);
  // "" while fine, else why nothing renders (e.g. no GL backend)
  std::string status() const;

 private:
  void Main();

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;
  bool has_request_ = false;
  RolloutRequest request_;
  bool has_frame_ = false;
  RolloutFrame frame_;
  std::string status_;
  std::thread thread_;
};

}  // namespace aro

#endif  // ARO_UI_ROLLOUT_RENDERER_H_
