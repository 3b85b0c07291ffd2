#include <cstdlib>

#include "app/worker_options.h"
#include "core/common/fs.h"

namespace aro {
namespace {

template <typename T>
void AddOptional(CLI::App* cmd, const std::string& name, std::optional<T>* target,
                 const std::string& help) {
  cmd->add_option_function<T>(
      name, [target](const T& v) { *target = v; }, help);
}

// the config file the LLM settings come from (docs/llm.md), if there is one
std::optional<std::string> ConfigFile(const LlmOverrides& llm) {
  if (llm.config_path) return llm.config_path;
  if (const char* env = std::getenv("ARO_LLM_CONFIG"); env && *env) return std::string(env);
  if (const char* home = std::getenv("HOME")) {
    std::string path = std::string(home) + "/.config/aro/config.json";
    if (FileExists(path)) return path;
  }
  return std::nullopt;
}

}  // namespace

void AddWorkerOptions(CLI::App* cmd, WorkerOverrides* o) {
  AddOptional<std::string>(cmd, "--backend", &o->backend,
                           "Where workers run: local (children of this process) or slurm (each "
                           "training, evaluation and render worker a Slurm job; docs/cluster.md)");
  AddOptional<std::string>(cmd, "--partition", &o->partition, "Slurm partition of the jobs");
  AddOptional<std::string>(cmd, "--account", &o->account, "Slurm account of the jobs");
  AddOptional<std::string>(cmd, "--qos", &o->qos, "Slurm QOS of the jobs");
  cmd->add_option("--sbatch-arg", o->sbatch_args,
                  "More sbatch arguments, one per flag (repeatable), e.g. --sbatch-arg=--mem=2G; "
                  "they override the loop's own");
  AddOptional<int>(cmd, "--slurm-retries", &o->retries,
                   "Resubmissions of a job lost to node failure, preemption, its time limit or a "
                   "killed process (default 2)");
  AddOptional<std::string>(cmd, "--slurm-worker", &o->worker,
                           "aro_worker as the nodes see it (default: the one beside aro)");
}

Status ResolveWorkerOptions(const WorkerOverrides& o, const LlmOverrides& llm, bool use_file,
                            RunConfig* config) {
  if (use_file) {
    if (auto path = ConfigFile(llm); path && FileExists(*path)) {
      auto j = ReadJson(*path);
      if (!j) return Status(MakeError("config " + *path + ": " + j.error()));
      if (j->is_object() && j->contains("backend")) {
        auto backend = ParseWorkerBackend(
            (*j)["backend"].is_string() ? (*j)["backend"].get<std::string>() : "");
        if (!backend)
          return Status(MakeError("config " + *path + ": \"backend\" is local or slurm"));
        config->backend = *backend;
      }
      if (j->is_object() && j->contains("slurm")) {
        if (!(*j)["slurm"].is_object())
          return Status(MakeError("config " + *path + ": \"slurm\" must be an object"));
        config->slurm = SlurmSettings::FromJson((*j)["slurm"]);
      }
    }
  }
  if (o.backend) {
    auto backend = ParseWorkerBackend(*o.backend);
    if (!backend) return Status(MakeError("--backend is local or slurm, not '" + *o.backend + "'"));
    config->backend = *backend;
  }
  if (o.partition) config->slurm.partition = *o.partition;
  if (o.account) config->slurm.account = *o.account;
  if (o.qos) config->slurm.qos = *o.qos;
  if (o.worker) config->slurm.worker = *o.worker;
  if (o.retries) {
    if (*o.retries < 0) return Status(MakeError("--slurm-retries must not be negative"));
    config->slurm.retries = *o.retries;
  }
  if (!o.sbatch_args.empty()) config->slurm.sbatch_args = o.sbatch_args;
  return Status::Ok();
}

}  // namespace aro
