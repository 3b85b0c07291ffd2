// `aro render PATH --out FILE.mp4`: a recorded episode (or the best one
// under a run, iteration or candidate folder) to a video; `aro bench
// render`: frames per second per GL backend and quality preset.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "app/command.h"
#include "core/common/fs.h"
#include "core/common/log.h"
#include "core/common/paths.h"
#include "core/render/episode_video.h"
#include "core/render/renderer.h"
#include "core/sim/episode.h"
#include "core/sim/robot.h"
#include "core/video/video_writer.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

// ------------------------------------------------------------ resolving PATH

// episode_ZZZ.json -> ZZZ, or -1
int EpisodeNumber(const fs::path& file) {
  std::string name = file.filename().string();
  const std::string prefix = "episode_";
  if (name.rfind(prefix, 0) != 0 || file.extension() != ".json") return -1;
  std::string digits = name.substr(prefix.size(), name.size() - prefix.size() - 5);
  if (digits.empty() || !std::all_of(digits.begin(), digits.end(), ::isdigit)) return -1;
  return std::stoi(digits);
}

char* Two(int n, char* buf) {
  std::snprintf(buf, 16, "%02d", n);
  return buf;
}

// The best candidate folder under `folder`: RUN/best.json {dir} or
// {iteration, candidate}, ITER/verdict.json {best_candidate} (docs/run-format.md);
// empty when none is recorded. Read leniently: the format may still move.
std::string BestCandidate(const fs::path& folder) {
  char a[16], b[16];
  auto usable = [&](fs::path p) {
    if (p.is_relative()) p = folder / p;
    return fs::is_directory(p) ? p.string() : std::string();
  };
  if (auto best = ReadJson((folder / "best.json").string()); best.ok() && best->is_object()) {
    for (const char* key : {"dir", "candidate_dir", "path"}) {
      if (best->contains(key) && (*best)[key].is_string()) {
        if (auto p = usable((*best)[key].get<std::string>()); !p.empty()) return p;
      }
    }
    if (best->contains("iteration") && (*best)["iteration"].is_number_integer() &&
        best->contains("candidate") && (*best)["candidate"].is_number_integer()) {
      std::string rel = std::string("iter_") + Two((*best)["iteration"].get<int>(), a) +
                        "/cand_" + Two((*best)["candidate"].get<int>(), b);
      if (auto p = usable(rel); !p.empty()) return p;
    }
  }
  if (auto verdict = ReadJson((folder / "verdict.json").string());
      verdict.ok() && verdict->is_object() && verdict->contains("best_candidate")) {
    const auto& c = (*verdict)["best_candidate"];
    if (c.is_string()) {
      if (auto p = usable(c.get<std::string>()); !p.empty()) return p;
    } else if (c.is_number_integer()) {
      if (auto p = usable(std::string("cand_") + Two(c.get<int>(), a)); !p.empty()) return p;
    }
  }
  return "";
}

// An episode file, or a folder holding .../eval/episode_*.json: the best
// candidate when the folder records one, else the last candidate folder in
// name order (the latest iteration). `episode` picks episode_ZZZ by number.
Result<std::string> ResolveEpisodePath(const std::string& path, int episode) {
  fs::path p(path);
  std::error_code ec;
  if (fs::is_regular_file(p, ec)) return path;
  if (!fs::is_directory(p, ec)) return MakeError(path + ": no such file or folder");
  std::string best = BestCandidate(p);
  if (!best.empty()) {
    spdlog::info("render: best candidate {}", best);
    p = best;
  }
  // eval folder -> its episodes
  std::map<std::string, std::map<int, std::string>> by_folder;
  for (auto it = fs::recursive_directory_iterator(p, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    if (!it->is_regular_file()) continue;
    int n = EpisodeNumber(it->path());
    if (n < 0 || it->path().parent_path().filename() != "eval") continue;
    by_folder[it->path().parent_path().string()][n] = it->path().string();
  }
  if (by_folder.empty()) return MakeError(path + ": no eval/episode_*.json under this folder");
  const auto& [folder, episodes] = *by_folder.rbegin();
  if (by_folder.size() > 1) spdlog::info("render: {} candidates; using the last, {}", by_folder.size(), folder);
  auto chosen = episodes.find(episode);
  if (chosen == episodes.end()) {
    return MakeError(folder + ": no episode_" + std::to_string(episode) + " (it has " +
                     std::to_string(episodes.size()) + " episodes, numbered from " +
                     std::to_string(episodes.begin()->first) + ")");
  }
  return chosen->second;
}

struct RenderCliOptions {
  std::string path;
  std::string out;
  std::string keyframes;
  std::string gl = "auto";
  std::string quality = "fast";
  int episode = 0;
  bool no_overlay = false;
  RenderOptions render;
};

void SetUpRender(CLI::App& root, CommandContext& context) {
  auto* opt = new RenderCliOptions();
  auto* cmd = root.add_subcommand(
      "render", "Render a recorded episode to MP4: PATH is an episode JSON file or a run, "
                "iteration or candidate folder");
  cmd->add_option("path", opt->path, "Episode file, or RUN[/ITER[/CANDIDATE]] folder")->required();
  cmd->add_option("--out", opt->out, "Output video (.mp4)")->required();
  cmd->add_option("--keyframes", opt->keyframes, "Also write a PNG strip of keyframes here");
  cmd->add_option("--width", opt->render.width, "Frame width (even)")->check(CLI::Range(16, 8192));
  cmd->add_option("--height", opt->render.height, "Frame height (even)")->check(CLI::Range(16, 8192));
  cmd->add_option("--fps", opt->render.fps,
                  "Video frame rate (default: the control rate, steps dropped above --max-fps)")
      ->check(CLI::Range(0.0, 1000.0));
  cmd->add_option("--max-fps", opt->render.max_fps, "Upper bound for the default frame rate")
      ->check(CLI::Range(1.0, 1000.0));
  cmd->add_option("--episode", opt->episode, "Episode number under a folder (episode_ZZZ.json)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--gl", opt->gl, "GL backend")->check(CLI::IsMember({"auto", "egl", "osmesa"}));
  cmd->add_option("--quality", opt->quality, "fast (no multisampling, shadows, reflections) or full")
      ->check(CLI::IsMember({"fast", "full"}));
  cmd->add_option("--crf", opt->render.crf, "x264 quality: 18 fine .. 30 small")->check(CLI::Range(0, 51));
  cmd->add_option("--codec", opt->render.codec, "auto, libx264 or mpeg4")
      ->check(CLI::IsMember({"auto", "libx264", "mpeg4"}));
  cmd->add_option("--task", opt->render.task, "Task sentence shown in the overlay");
  cmd->add_flag("--no-overlay", opt->no_overlay, "No step/time/reward text");
  cmd->callback([&context, opt] {
    auto fail = [&context](int code, const std::string& message) {
      std::fprintf(stderr, "aro render: %s\n", message.c_str());
      context.exit_code = code;
    };
    if (opt->render.width % 2 || opt->render.height % 2) return fail(2, "--width and --height must be even");
    opt->render.gl = *ParseGlBackend(opt->gl);
    opt->render.quality = *ParseRenderQuality(opt->quality);
    opt->render.overlay = !opt->no_overlay;
    auto episode_path = ResolveEpisodePath(opt->path, opt->episode);
    if (!episode_path.ok()) return fail(2, episode_path.error());
    auto episode = LoadEpisode(*episode_path);
    if (!episode.ok()) return fail(2, episode.error());
    auto mjcf = EpisodeMjcfPath(*episode, *episode_path);
    if (!mjcf.ok()) return fail(2, mjcf.error());
    auto out = RenderEpisodeVideo(*episode, *mjcf, opt->render, opt->out, opt->keyframes);
    if (!out.ok()) return fail(3, out.error());
    std::printf("%s: %d frames, %.2f fps, %.2f s, %s; %s\n", out->mp4_path.c_str(), out->frames,
                out->fps, out->duration_s, out->codec.c_str(), out->gl.c_str());
    if (!out->keyframes_path.empty()) std::printf("%s: %zu keyframes\n", out->keyframes_path.c_str(),
                                                  out->keyframe_states.size());
  });
}
ARO_REGISTER_COMMAND(60, SetUpRender);

// ------------------------------------------------------------ benchmark

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// A hopper moving under a smooth open-loop action: varied poses to draw.
Result<RecordedEpisode> BenchEpisode(const mjModel* m, int states) {
  RecordedEpisode e;
  e.robot = "hopper";
  DataPtr d(mj_makeData(m));
  const int frame_skip = 4;
  e.dt = m->opt.timestep * frame_skip;
  for (int t = 0; t < states; ++t) {
    e.qpos.emplace_back(d->qpos, d->qpos + m->nq);
    e.qvel.emplace_back(d->qvel, d->qvel + m->nv);
    if (t + 1 == states) break;
    std::vector<double> a(m->nu);
    for (int i = 0; i < m->nu; ++i) a[i] = 0.4 * std::sin(0.05 * t + i);
    std::copy(a.begin(), a.end(), d->ctrl);
    for (int k = 0; k < frame_skip; ++k) mj_step(m, d.get());
    e.action.push_back(a);
    e.reward.push_back(0);
  }
  return e;
}

// One backend and preset, in this process: prints key=value lines.
int BenchOne(GlBackend gl, RenderQuality quality, int frames, int width, int height) {
  std::string prefix = std::string(GlBackendName(gl)) + "_" + RenderQualityName(quality);
  auto spec = FindRobot("hopper");
  if (!spec.ok()) return std::fprintf(stderr, "%s\n", spec.error().c_str()), 3;
  auto model = LoadModel(spec->mjcf_path);
  if (!model.ok()) return std::fprintf(stderr, "%s\n", model.error().c_str()), 3;
  const mjModel* m = model->get();
  auto episode = BenchEpisode(m, frames);
  RenderOptions options;
  options.width = width;
  options.height = height;
  options.gl = gl;
  options.quality = quality;
  auto t0 = std::chrono::steady_clock::now();
  auto renderer = Renderer::Create(m, options);
  if (!renderer.ok()) {
    std::printf("%s_error=%s\n", prefix.c_str(), renderer.error().c_str());
    return 1;
  }
  double setup = Since(t0);
  DataPtr d(mj_makeData(m));
  std::vector<uint8_t> rgb;
  auto draw = [&](int t) {
    std::copy(episode->qpos[t].begin(), episode->qpos[t].end(), d->qpos);
    std::copy(episode->qvel[t].begin(), episode->qvel[t].end(), d->qvel);
    mj_forward(m, d.get());
    OverlayInfo overlay;
    overlay.step = t;
    return (*renderer)->Render(d.get(), &overlay, &rgb);
  };
  (void)draw(0);  // warm-up: shader compilation, texture upload
  t0 = std::chrono::steady_clock::now();
  for (int t = 0; t < frames; ++t) (void)draw(t);
  double render_fps = frames / Since(t0);

  std::string tmp = fs::temp_directory_path() / ("aro_bench_render_" + prefix + ".mp4");
  VideoOptions video;
  video.width = width;
  video.height = height;
  video.fps = 1.0 / episode->dt;
  t0 = std::chrono::steady_clock::now();
  auto writer = VideoWriter::Open(tmp, video);
  double encode_fps = 0;
  std::string codec;
  if (writer.ok()) {
    codec = (*writer)->codec_name();
    for (int t = 0; t < frames; ++t) {
      (void)draw(t);
      (void)(*writer)->AddFrame(rgb.data(), true);
    }
    (void)(*writer)->Close();
    encode_fps = frames / Since(t0);
  } else {
    std::fprintf(stderr, "%s\n", writer.error().c_str());
  }
  std::remove(tmp.c_str());
  std::printf("%s_platform=%s\n", prefix.c_str(), (*renderer)->context().platform().c_str());
  std::printf("%s_gl=%s | %s\n", prefix.c_str(), (*renderer)->context().gl_version().c_str(),
              (*renderer)->context().gl_renderer().c_str());
  std::printf("%s_setup_s=%.3f\n", prefix.c_str(), setup);
  std::printf("%s_codec=%s\n", prefix.c_str(), codec.c_str());
  std::printf("%s_render_fps=%.1f\n", prefix.c_str(), render_fps);
  std::printf("%s_render_encode_fps=%.1f\n", prefix.c_str(), encode_fps);
  renderer->reset();
  return 0;
}

// encoder alone, on a synthetic moving image
double EncodeOnlyFps(int frames, int width, int height) {
  std::string tmp = fs::temp_directory_path() / "aro_bench_encode.mp4";
  VideoOptions video;
  video.width = width;
  video.height = height;
  video.fps = 60;
  auto writer = VideoWriter::Open(tmp, video);
  if (!writer.ok()) return 0;
  std::vector<uint8_t> rgb(static_cast<size_t>(width) * height * 3);
  auto t0 = std::chrono::steady_clock::now();
  for (int f = 0; f < frames; ++f) {
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        uint8_t* p = &rgb[(static_cast<size_t>(y) * width + x) * 3];
        p[0] = static_cast<uint8_t>(x + f);
        p[1] = static_cast<uint8_t>(y);
        p[2] = static_cast<uint8_t>((x / 40 + y / 40 + f / 10) % 2 ? 200 : 40);
      }
    (void)(*writer)->AddFrame(rgb.data(), false);
  }
  (void)(*writer)->Close();
  double fps = frames / Since(t0);
  std::remove(tmp.c_str());
  return fps;
}

struct BenchOptions {
  int frames = 0;  // 0: 240 fast, 40 full
  int width = 640;
  int height = 480;
  std::string only;  // "backend:quality": run that one in this process
};

void SetUpBenchRender(CLI::App& root, CommandContext& context) {
  auto* bench = GetOrAddGroup(root, "bench", "Benchmarks (not tests): speed and learning quality");
  auto* opt = new BenchOptions();
  auto* cmd = bench->add_subcommand(
      "render", "Render and render+encode frames per second per GL backend and quality preset");
  cmd->add_option("--frames", opt->frames, "Frames per measurement (default 240 fast, 40 full)")
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--width", opt->width, "Frame width (even)")->check(CLI::Range(16, 8192));
  cmd->add_option("--height", opt->height, "Frame height (even)")->check(CLI::Range(16, 8192));
  cmd->add_option("--only", opt->only, "One BACKEND:QUALITY (egl:fast ...), in this process");
  cmd->callback([&context, opt] {
    if (opt->width % 2 || opt->height % 2) {
      std::fprintf(stderr, "aro bench render: --width and --height must be even\n");
      context.exit_code = 2;
      return;
    }
    auto frames_for = [&](RenderQuality q) {
      return opt->frames > 0 ? opt->frames : (q == RenderQuality::kFast ? 240 : 40);
    };
    if (!opt->only.empty()) {
      size_t colon = opt->only.find(':');
      auto gl = ParseGlBackend(opt->only.substr(0, colon));
      auto quality = ParseRenderQuality(colon == std::string::npos ? "fast" : opt->only.substr(colon + 1));
      if (!gl.ok() || !quality.ok() || *gl == GlBackend::kAuto) {
        std::fprintf(stderr, "aro bench render: --only wants egl:fast, osmesa:full, ...\n");
        context.exit_code = 2;
        return;
      }
      context.exit_code = BenchOne(*gl, *quality, frames_for(*quality), opt->width, opt->height);
      return;
    }
    // each backend in its own process: MuJoCo binds its GL functions to
    // one platform library per process
    std::map<std::string, std::string> results;
    std::vector<std::string> order;
    bool any = false;
    for (const char* gl : {"osmesa", "egl"}) {
      for (const char* quality : {"fast", "full"}) {
        RenderQuality q = *ParseRenderQuality(quality);
        std::string command = "'" + SelfExecutable() + "' bench render --only " + gl + ":" +
                              quality + " --frames " + std::to_string(frames_for(q)) +
                              " --width " + std::to_string(opt->width) + " --height " +
                              std::to_string(opt->height) + " 2>/dev/null";
        std::fprintf(stderr, "aro bench render: %s %s ...\n", gl, quality);
        FILE* pipe = popen(command.c_str(), "r");
        if (pipe == nullptr) continue;
        char line[1024];
        while (std::fgets(line, sizeof(line), pipe) != nullptr) {
          std::string s(line);
          while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
          size_t eq = s.find('=');
          if (eq == std::string::npos) continue;
          std::string key = s.substr(0, eq);
          if (!results.count(key)) order.push_back(key);
          results[key] = s.substr(eq + 1);
        }
        int rc = pclose(pipe);
        if (rc == 0) any = true;
      }
    }
    double encode_fps = EncodeOnlyFps(240, opt->width, opt->height);
    std::printf("\nrender benchmark, %dx%d, hopper, one process per backend\n", opt->width,
                opt->height);
    std::printf("%-8s %-5s %-26s %12s %19s\n", "backend", "mode", "platform", "render fps",
                "render+encode fps");
    for (const char* gl : {"osmesa", "egl"}) {
      for (const char* quality : {"fast", "full"}) {
        std::string prefix = std::string(gl) + "_" + quality;
        if (results.count(prefix + "_error")) {
          std::printf("%-8s %-5s unavailable: %s\n", gl, quality, results[prefix + "_error"].c_str());
          continue;
        }
        std::printf("%-8s %-5s %-26s %12s %19s\n", gl, quality,
                    results[prefix + "_platform"].c_str(), results[prefix + "_render_fps"].c_str(),
                    results[prefix + "_render_encode_fps"].c_str());
      }
    }
    std::printf("encoder alone (%s, veryfast): %.1f fps\n\n", HaveX264() ? "libx264" : "mpeg4",
                encode_fps);
    for (const auto& key : order) std::printf("%s=%s\n", key.c_str(), results[key].c_str());
    std::printf("encode_only_fps=%.1f\n", encode_fps);
    double best_fast = 0;
    for (const char* gl : {"osmesa", "egl"}) {
      auto it = results.find(std::string(gl) + "_fast_render_encode_fps");
      if (it != results.end()) best_fast = std::max(best_fast, std::atof(it->second.c_str()));
    }
    std::printf("target_fast_render_encode_fps=60\n");
    std::printf("target_met=%s\n", best_fast >= 60 ? "true" : "false");
    context.exit_code = any ? 0 : 3;
  });
}
ARO_REGISTER_COMMAND(91, SetUpBenchRender);

}  // namespace
}  // namespace aro
