// aro_worker: the process the loop starts for training, evaluation,
// rendering and smoke tests (core/loop/worker_entry.h). Generated code only
// ever runs in such a process, inside its sandbox.
#include "core/common/log.h"
#include "core/common/mujoco_handlers.h"
#include "core/loop/worker_entry.h"

int main(int argc, char** argv) {
  // first: MuJoCo's default error handler would wait for Enter
  if (!aro::InstallMujocoHandlers()) return 3;
  aro::InitLogging();
  return aro::WorkerMain(argc, argv);
}
