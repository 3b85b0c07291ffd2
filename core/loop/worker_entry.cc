#include "core/loop/worker_entry.h"

#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/codegen/smoke.h"
#include "core/codegen/worker.h"
#include "core/loop/slurm.h"
#include "core/loop/workers.h"
#include "core/render/episode_video.h"

namespace aro {
namespace {

int Usage(const std::string& why) {
  std::fprintf(stderr,
               "aro_worker: %s\n"
               "usage: aro_worker train --dir CAND | evaluate REQUEST | "
               "render EPISODE --out MP4 [--keyframes PNG] [--quality fast|full] | "
               "smoke REQUEST | ping | job SPEC\n"
               "(started by the ARO loop; not for direct use)\n",
               why.c_str());
  return 2;
}

int Train(const std::vector<std::string>& args) {
  if (args.size() != 2 || args[0] != "--dir") return Usage("train needs --dir CAND");
  ChildChannel channel = ChildChannel::FromEnvironment();
  return RunTrainWorker(args[1], channel);
}

int Evaluate(const std::vector<std::string>& args) {
  if (args.size() != 1) return Usage("evaluate needs one JSON request");
  ChildChannel channel = ChildChannel::FromEnvironment();
  auto request = nlohmann::json::parse(args[0], nullptr, /*allow_exceptions=*/false);
  if (request.is_discarded() || !request.is_object()) {
    channel.Send(MessageToJson(ErrorMessage{"bad evaluate request (not a JSON object)"}));
    return 2;
  }
  return RunEvaluateWorker(EvaluateRequest::FromJson(request), channel);
}

int Render(const std::vector<std::string>& args) {
  if (args.empty()) return Usage("render needs an episode file");
  std::string episode_path = args[0], out, keyframes, quality = "fast";
  for (size_t i = 1; i < args.size(); i += 2) {
    if (i + 1 >= args.size()) return Usage("render: " + args[i] + " needs a value");
    if (args[i] == "--out") out = args[i + 1];
    else if (args[i] == "--keyframes") keyframes = args[i + 1];
    else if (args[i] == "--quality") quality = args[i + 1];
    else return Usage("render: unknown option " + args[i]);
  }
  if (out.empty()) return Usage("render needs --out");
  auto parsed_quality = ParseRenderQuality(quality);
  if (!parsed_quality) return Usage("render: --quality is fast or full");
  auto episode = LoadEpisode(episode_path);
  if (!episode) return std::fprintf(stderr, "%s\n", episode.error().c_str()), 2;
  auto mjcf = EpisodeMjcfPath(*episode, episode_path);
  if (!mjcf) return std::fprintf(stderr, "%s\n", mjcf.error().c_str()), 2;
  RenderOptions options;
  options.quality = *parsed_quality;
  auto rendered = RenderEpisodeVideo(*episode, *mjcf, options, out, keyframes);
  if (!rendered) return std::fprintf(stderr, "%s\n", rendered.error().c_str()), 3;
  std::printf("%s: %d frames, %.2f fps; %s\n", rendered->mp4_path.c_str(), rendered->frames,
              rendered->fps, rendered->gl.c_str());
  return 0;
}

}  // namespace

int WorkerMain(int argc, char** argv) {
  if (argc < 2) return Usage("no work named");
  const std::string work = argv[1];
  std::vector<std::string> args(argv + 2, argv + argc);
  if (work == "train") return Train(args);
  if (work == "evaluate") return Evaluate(args);
  if (work == "render") return Render(args);
  // a Slurm job's main process (core/loop/slurm.h)
  if (work == "job") {
    if (args.size() != 1) return Usage("job needs one spec file");
    return RunSlurmJob(args[0]);
  }
  if (work == "smoke" || work == "ping") {
    // SmokeWorkerMain reads argv as `PROGRAM worker smoke|ping [REQUEST]`
    std::vector<std::string> shifted = {argv[0], "worker"};
    for (int i = 1; i < argc; ++i) shifted.push_back(argv[i]);
    std::vector<char*> ptrs;
    for (auto& s : shifted) ptrs.push_back(s.data());
    int code = SmokeWorkerMain(static_cast<int>(ptrs.size()), ptrs.data());
    return code < 0 ? 2 : code;
  }
  return Usage("unknown work '" + work + "'");
}

}  // namespace aro
