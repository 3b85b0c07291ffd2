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
  return RenderEpisodeVideo(episode, model->get(), options, mp4_path, keyframes_png_path);
}

namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// The episode must fit the model, and H.264 wants even frame sizes.
Status CheckRenderInputs(const RecordedEpisode& episode, const mjModel* model,
                         const RenderOptions& options) {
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
  return Status::Ok();
}

// Which of `frames` frames become keyframes: `n` evenly spaced, first and
// last included.
std::vector<int> KeyFrames(int n, int frames) {
  std::vector<int> key_frames;
  for (int k = 0; k < n; ++k) {
    key_frames.push_back(
        n == 1 ? 0
               : static_cast<int>(std::llround(static_cast<double>(k) * (frames - 1) / (n - 1))));
  }
  return key_frames;
}

Result<std::unique_ptr<VideoWriter>> OpenVideo(const std::string& mp4_path,
                                               const RenderOptions& options, double fps) {
  VideoOptions video;
  video.width = options.width;
  video.height = options.height;
  video.fps = fps;
  video.crf = options.crf;
  video.codec = options.codec;
  // the video's folder may not exist yet, as the keyframes' may not
  const std::string parent = std::filesystem::path(mp4_path).parent_path().string();
  if (!parent.empty())
    if (Status made = MakeDirs(parent); !made) return MakeError(made.error());
  return VideoWriter::Open(mp4_path, video);
}

// The overlay of state t: its reward and the sum up to it (cumulative[t]).
OverlayInfo StateOverlay(const RecordedEpisode& episode, const std::vector<double>& cumulative,
                         int t, double dt) {
  OverlayInfo overlay;
  overlay.step = t;
  overlay.time = t * dt;
  overlay.has_reward = !episode.reward.empty();
  overlay.reward =
      t > 0 && t - 1 < static_cast<int>(episode.reward.size()) ? episode.reward[t - 1] : 0.0;
  overlay.total = cumulative[t];
  return overlay;
}

// Sets state t as recorded; mj_forward recomputes what the camera sees.
void SetRecordedState(const RecordedEpisode& episode, int t, double dt, const mjModel* model,
                      mjData* data) {
  mj_resetData(model, data);
  std::copy(episode.qpos[t].begin(), episode.qpos[t].end(), data->qpos);
  std::copy(episode.qvel[t].begin(), episode.qvel[t].end(), data->qvel);
  if (t < static_cast<int>(episode.action.size()) &&
      static_cast<int>(episode.action[t].size()) == model->nu) {
    std::copy(episode.action[t].begin(), episode.action[t].end(), data->ctrl);
  }
  data->time = t * dt;
  mj_forward(model, data);
}

// Renders out->frames frames at out->fps: every one into `writer` when there
// is one, the keyframes into `keys` (their states into out->keyframe_states).
// Adds the encoding time to out->encode_s.
Status RenderFrames(const RecordedEpisode& episode, const mjModel* model,
                    const RenderOptions& options, double dt, const std::vector<int>& key_frames,
                    Renderer* renderer, VideoWriter* writer, std::vector<Image>* keys,
                    RenderOutputs* out) {
  const int states = static_cast<int>(episode.qpos.size());
  DataPtr data(mj_makeData(model));
  if (data == nullptr) return MakeError("render: cannot allocate mjData");
  std::vector<double> cumulative(states, 0.0);
  for (int t = 1; t < states; ++t) {
    double r = t - 1 < static_cast<int>(episode.reward.size()) ? episode.reward[t - 1] : 0.0;
    cumulative[t] = cumulative[t - 1] + r;
  }

  std::vector<uint8_t> rgb;
  size_t next_key = 0;
  Status status;
  for (int frame = 0; frame < out->frames && status.ok(); ++frame) {
    bool is_key = next_key < key_frames.size() && key_frames[next_key] == frame;
    if (!writer && !is_key) continue;
    int t = StateForFrame(frame, out->fps, dt, states);
    SetRecordedState(episode, t, dt, model, data.get());
    if (is_key) {
      // keyframes without the overlay: text is unreadable at thumbnail size
      status = renderer->Render(data.get(), nullptr, &rgb);
      if (!status.ok()) break;
    }
    while (is_key && next_key < key_frames.size() && key_frames[next_key] == frame) {
      Image full = MakeImage(rgb.data(), options.width, options.height, /*bottom_up=*/true);
      keys->push_back(ResizeImage(full, options.keyframe_width, options.keyframe_height));
      out->keyframe_states.push_back(t);
      ++next_key;
    }
    if (writer) {
      OverlayInfo overlay = StateOverlay(episode, cumulative, t, dt);
      status = renderer->Render(data.get(), &overlay, &rgb);
      if (!status.ok()) break;
      auto encode_start = std::chrono::steady_clock::now();
      status = writer->AddFrame(rgb.data(), /*bottom_up=*/true);
      out->encode_s += Seconds(encode_start);
    }
  }
  return status;
}

}  // namespace

Result<RenderOutputs> RenderEpisodeVideo(const RecordedEpisode& episode, const mjModel* model,
                                         const RenderOptions& options, const std::string& mp4_path,
                                         const std::string& keyframes_png_path) {
  auto start = std::chrono::steady_clock::now();
  if (Status checked = CheckRenderInputs(episode, model, options); !checked.ok()) {
    return MakeError(checked.error());
  }
  int states = static_cast<int>(episode.qpos.size());
  double dt = episode.dt > 0 ? episode.dt : model->opt.timestep;
  RenderOutputs out;
  out.fps = VideoFps(dt, options);
  double duration = (states - 1) * dt;
  out.frames = std::max(1, static_cast<int>(std::floor(duration * out.fps + 1e-6)) + 1);
  out.duration_s = out.frames / out.fps;
  std::vector<int> key_frames;
  if (!keyframes_png_path.empty() && options.keyframes > 0) {
    key_frames = KeyFrames(options.keyframes, out.frames);
  }
  if (mp4_path.empty() && key_frames.empty()) return out;

  auto renderer = Renderer::Create(model, options);
  if (!renderer.ok()) return MakeError(renderer.error());
  out.gl = (*renderer)->context().Describe();
  std::unique_ptr<VideoWriter> writer;
  if (!mp4_path.empty()) {
    auto opened = OpenVideo(mp4_path, options, out.fps);
    if (!opened.ok()) return MakeError(opened.error());
    writer = std::move(opened).value();
    out.codec = writer->codec_name();
  }

  std::vector<Image> keys;
  Status rendered = RenderFrames(episode, model, options, dt, key_frames, renderer->get(),
                                 writer.get(), &keys, &out);
  if (!rendered.ok()) return MakeError(rendered.error());
  if (writer) {
    auto encode_start = std::chrono::steady_clock::now();
    if (Status s = writer->Close(); !s.ok()) return MakeError(s.error());
    out.encode_s += Seconds(encode_start);
    out.mp4_path = mp4_path;
  }
  if (!keys.empty()) {
    auto strip = ConcatHorizontal(keys);
    if (!strip.ok()) return MakeError(strip.error());
    if (Status s = WritePng(keyframes_png_path, *strip); !s.ok()) return MakeError(s.error());
    out.keyframes_path = keyframes_png_path;
  }
  out.render_s = Seconds(start) - out.encode_s;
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
