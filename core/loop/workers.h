// The child-process side of the loop (run by aro_worker, worker_entry.h):
// `train --dir CAND` trains one reward candidate and records its evaluation
// episodes; `evaluate REQUEST` runs an evaluation library over recorded
// episodes. Both enter the sandbox before they load generated code and
// report over the worker channel (core/codegen/worker.h) in JSON lines:
//
//   train:    the WorkerMessage types of core/protocol/worker_messages.h
//             (training records, warm_start once when job.json asks for a
//             warm start, progress, then stopped or done; error before a
//             failing exit). The train worker also reads train/control.json
//             at each log record (TrainControlRecord): a cut ends training
//             as if the budget were spent, more threads apply at once.
//   evaluate: an EpisodeMetricsMessage (the metrics of each episode), or an
//             error; the request is an EvaluateRequest
#ifndef ARO_CORE_LOOP_WORKERS_H_
#define ARO_CORE_LOOP_WORKERS_H_

#include <nlohmann/json.hpp>

#include "core/codegen/worker.h"
#include "core/common/result.h"
#include "core/protocol/worker_messages.h"
#include "core/rl/sac_config.h"
#include "core/run/records.h"

namespace aro {

// Exit codes: 0 ok, 2 bad job, 4 the reward produced a non-finite value,
// 5 the evaluation function failed, 3 anything else, kTrainStoppedExit when
// SIGTERM asked training to stop (it checkpoints first, so resume loses
// nothing).
constexpr int kTrainStoppedExit = 6;
int RunTrainWorker(const std::string& candidate_dir, ChildChannel& channel);
int RunEvaluateWorker(const EvaluateRequest& request, ChildChannel& channel);

// The SAC settings of a candidate's training run: the job's steps and seed,
// schedules scaled to the run's length, then the job's overrides. The loop
// sizes a candidate's checkpoint with it too.
Result<SacConfig> TrainConfig(const JobRecord& job);

}  // namespace aro

#endif  // ARO_CORE_LOOP_WORKERS_H_
