// aro_smoke_worker: a lean child for smoke tests. The aro executable links
// LibTorch, FFmpeg and the GUI, which costs seconds per start; this one links
// only MuJoCo and the codegen runtime. SmokeTest prefers it when it sits next
// to the running executable.
#include "core/codegen/smoke.h"
#include "core/common/mujoco_handlers.h"

int main(int argc, char** argv) {
  if (!aro::InstallMujocoHandlers()) return 3;
  int code = aro::SmokeWorkerMain(argc, argv);
  return code < 0 ? 2 : code;
}
