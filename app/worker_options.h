// Where the loop's workers run: --backend local|slurm and the Slurm job
// options (--partition, --account, --qos, --sbatch-arg, --slurm-retries,
// --slurm-worker) of `aro run`, `aro resume` and `aro bench tasks|basic`,
// resolved as flags > config file ("backend" and "slurm" in the file
// --llm-config names, else $ARO_LLM_CONFIG, else ~/.config/aro/config.json)
// > defaults (docs/cluster.md).
#ifndef ARO_APP_WORKER_OPTIONS_H_
#define ARO_APP_WORKER_OPTIONS_H_

#include <CLI/CLI.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/llm/settings.h"
#include "core/run/records.h"

namespace aro {

struct WorkerOverrides {
  std::optional<std::string> backend, partition, account, qos, worker;
  std::vector<std::string> sbatch_args;
  std::optional<int> retries;
  bool any() const {
    return backend || partition || account || qos || worker || retries || !sbatch_args.empty();
  }
};

// Adds the flags to `cmd`; the values land in *overrides (must outlive parsing).
void AddWorkerOptions(CLI::App* cmd, WorkerOverrides* overrides);

// Sets config->backend and config->slurm: the flags over `config_file`'s keys
// (when `use_file`) over what *config holds.
Status ResolveWorkerOptions(const WorkerOverrides& overrides, const LlmOverrides& llm,
                            bool use_file, RunConfig* config);

}  // namespace aro

#endif  // ARO_APP_WORKER_OPTIONS_H_
