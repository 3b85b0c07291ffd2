#include "core/render/episode_video.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "core/common/fs.h"
#include "core/common/log.h"
#include "core/sim/robot.h"
#include "core/video/image.h"
#include "core/video/video_writer.h"

namespace aro {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace

double VideoFps(double dt, const RenderOptions& options) {
  if (options.fps > 0) return options.fps;
  if (!(dt > 0)) return 30;
  double rate = 1.0 / dt;
  double max_fps = options.max_fps > 0 ? options.max_fps : 60;
  // drop whole steps so that every frame is a recorded state
  double stride = std::max(1.0, std::ceil(rate / max_fps - 1e-9));
  return rate / stride;
}

int StateForFrame(int frame, double fps, double dt, int states) {
  if (states <= 1 || !(dt > 0)) return 0;
  double t = frame / fps;
  int state = static_cast<int>(std::llround(t / dt));
  return std::clamp(state, 0, states - 1);
}

Result<RenderOutputs> RenderEpisodeVideo(const RecordedEpisode& episode,
                                         const std::string& mjcf_path,
                                         const RenderOptions& options,
                                         const std::string& mp4_path,
                                         const std::string& keyframes_png_path) {
  auto model = LoadModel(mjcf_path);
  if (!model.ok()) return MakeError(model.error());
  auto outputs = RenderEpisodeVideo(episode, *model, options, mp4_path, keyframes_png_path);
  mj_deleteModel(*model);
  return outputs;
}

Result<RenderOutputs> RenderEpisodeVideo(const RecordedEpisode& episode, const mjModel* model,
                                         const RenderOptions& options,
                                         const std::string& mp4_path,
                                         const std::string& keyframes_png_path) {
  auto start = std::chrono::steady_clock::now();
  int states = static_cast<int>(episode.qpos.size());
  if (states == 0) return MakeError("render: the episode has no states");
  if (episode.qvel.size() != episode.qpos.size()) {
    return MakeError("render: the episode has " + std::to_string(episode.qpos.size()) +
                     " qpos rows but " + std::to_string(episode.qvel.size()) + " qvel rows");
  }
  for (int t = 0; t < states; ++t) {
    if (static_cast<int>(episode.qpos[t].size()) != model->nq ||
        static_cast<int>(episode.qvel[t].size()) != model->nv) {
      return MakeError("render: episode state " + std::to_string(t) + " has nq=" +
                       std::to_string(episode.qpos[t].size()) + " nv=" +
                       std::to_string(episode.qvel[t].size()) + " but the model has nq=" +
                       std::to_string(model->nq) + " nv=" + std::to_string(model->nv));
    }
  }
  if (options.width % 2 || options.height % 2) {
    return MakeError("render: width and height must be even for video");
  }
  double dt = episode.dt > 0 ? episode.dt : model->opt.timestep;
  RenderOutputs out;
  out.fps = VideoFps(dt, options);
  double duration = (states - 1) * dt;
  out.frames = std::max(1, static_cast<int>(std::floor(duration * out.fps + 1e-6)) + 1);
  out.duration_s = out.frames / out.fps;

  // which frames become keyframes: evenly spaced, first and last included
  std::vector<int> key_frames;
  if (!keyframes_png_path.empty() && options.keyframes > 0) {
    int n = options.keyframes;
    for (int k = 0; k < n; ++k) {
      key_frames.push_back(n == 1 ? 0 : static_cast<int>(std::llround(
                                            static_cast<double>(k) * (out.frames - 1) / (n - 1))));
    }
  }
  if (mp4_path.empty() && key_frames.empty()) return out;

  auto renderer = Renderer::Create(model, options);
  if (!renderer.ok()) return MakeError(renderer.error());
  out.gl = (*renderer)->context().Describe();

  std::unique_ptr<VideoWriter> writer;
  if (!mp4_path.empty()) {
    VideoOptions video;
    video.width = options.width;
    video.height = options.height;
    video.fps = out.fps;
    video.crf = options.crf;
    video.codec = options.codec;
    auto opened = VideoWriter::Open(mp4_path, video);
    if (!opened.ok()) return MakeError(opened.error());
    writer = std::move(opened).value();
    out.codec = writer->codec_name();
  }

  mjData* data = mj_makeData(model);
  if (data == nullptr) return MakeError("render: cannot allocate mjData");
  std::vector<double> cumulative(states, 0.0);
  for (int t = 1; t < states; ++t) {
    double r = t - 1 < static_cast<int>(episode.reward.size()) ? episode.reward[t - 1] : 0.0;
    cumulative[t] = cumulative[t - 1] + r;
  }

  std::vector<uint8_t> rgb;
  std::vector<Image> keys;
  size_t next_key = 0;
  Status status;
  double encode_s = 0;
  for (int frame = 0; frame < out.frames && status.ok(); ++frame) {
    bool is_key = next_key < key_frames.size() && key_frames[next_key] == frame;
    if (!writer && !is_key) continue;
    int t = StateForFrame(frame, out.fps, dt, states);
    // state t as recorded; mj_forward recomputes what the camera sees
    mj_resetData(model, data);
    std::copy(episode.qpos[t].begin(), episode.qpos[t].end(), data->qpos);
    std::copy(episode.qvel[t].begin(), episode.qvel[t].end(), data->qvel);
    if (t < static_cast<int>(episode.action.size()) &&
        static_cast<int>(episode.action[t].size()) == model->nu) {
      std::copy(episode.action[t].begin(), episode.action[t].end(), data->ctrl);
    }
    data->time = t * dt;
    mj_forward(model, data);

    OverlayInfo overlay;
    overlay.step = t;
    overlay.time = t * dt;
    overlay.has_reward = !episode.reward.empty();
    overlay.reward = t > 0 && t - 1 < static_cast<int>(episode.reward.size())
                         ? episode.reward[t - 1] : 0.0;
    overlay.total = cumulative[t];
    if (is_key) {
      // keyframes without the overlay: text is unreadable at thumbnail size
      status = (*renderer)->Render(data, nullptr, &rgb);
      if (!status.ok()) break;
    }
    while (is_key && next_key < key_frames.size() && key_frames[next_key] == frame) {
      Image full = MakeImage(rgb.data(), options.width, options.height, /*bottom_up=*/true);
      keys.push_back(ResizeImage(full, options.keyframe_width, options.keyframe_height));
      out.keyframe_states.push_back(t);
      ++next_key;
    }
    if (writer) {
      status = (*renderer)->Render(data, &overlay, &rgb);
      if (!status.ok()) break;
      auto encode_start = std::chrono::steady_clock::now();
      status = writer->AddFrame(rgb.data(), /*bottom_up=*/true);
      encode_s += Seconds(encode_start);
    }
  }
  mj_deleteData(data);
  if (!status.ok()) return MakeError(status.error());

  if (writer) {
    auto encode_start = std::chrono::steady_clock::now();
    if (Status s = writer->Close(); !s.ok()) return MakeError(s.error());
    encode_s += Seconds(encode_start);
    out.mp4_path = mp4_path;
  }
  if (!keys.empty()) {
    auto strip = ConcatHorizontal(keys);
    if (!strip.ok()) return MakeError(strip.error());
    if (Status s = WritePng(keyframes_png_path, *strip); !s.ok()) return MakeError(s.error());
    out.keyframes_path = keyframes_png_path;
  }
  out.encode_s = encode_s;
  out.render_s = Seconds(start) - encode_s;
  spdlog::info("render: {} frames at {:.2f} fps ({}), {:.2f} s rendering, {:.2f} s encoding",
               out.frames, out.fps, out.codec.empty() ? "keyframes only" : out.codec,
               out.render_s, out.encode_s);
  return out;
}

Result<std::string> EpisodeMjcfPath(const RecordedEpisode& episode, const std::string& episode_path) {
  auto spec = FindRobot(episode.robot);
  if (spec.ok() && FileExists(spec->mjcf_path)) return spec->mjcf_path;
  namespace fs = std::filesystem;
  fs::path beside = fs::path(episode_path).parent_path() / episode.robot;
  if (!episode.robot.empty() && fs::is_regular_file(beside)) return beside.string();
  return MakeError("robot '" + episode.robot + "' of " + episode_path + ": " +
                   (spec.ok() ? spec->mjcf_path + " not found" : spec.error()));
}

}  // namespace aro
