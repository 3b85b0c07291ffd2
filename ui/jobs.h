// Background jobs of the workbench, so the GUI thread never blocks: the
// in-app reward check (screen, compile, smoke test) and the video export
// (`aro render CAND --out FILE.mp4` as a child process). A job runs on its
// own thread; its state is an atomic and its result a JSON value taken under
// a short lock, as ImHex's task manager does.
//
// Threading: Start, state and result are for the GUI thread; the work runs
// on the job's thread.
#ifndef ARO_UI_JOBS_H_
#define ARO_UI_JOBS_H_

#include <atomic>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

namespace aro {

enum class JobState { kIdle, kRunning, kDone, kFailed };
const char* JobStateName(JobState state);

class BackgroundJob {
 public:
  BackgroundJob() = default;
  ~BackgroundJob();  // waits for the work (asks it to stop first)
  BackgroundJob(const BackgroundJob&) = delete;
  BackgroundJob& operator=(const BackgroundJob&) = delete;

  // Runs `work` on a new thread; false if one is still running. The work
  // returns its result with "ok": bool; an exception fails the job.
  bool Start(std::string name, std::function<nlohmann::json(const std::atomic<bool>& stop)> work);
  JobState state() const { return state_.load(); }
  bool running() const { return state() == JobState::kRunning; }
  const std::string& name() const { return name_; }
  nlohmann::json result() const;
  double started_at() const { return started_at_; }
  void RequestStop() { stop_.store(true); }

 private:
  std::string name_;
  std::thread thread_;
  std::atomic<JobState> state_{JobState::kIdle};
  std::atomic<bool> stop_{false};
  mutable std::mutex mutex_;
  nlohmann::json result_;
  double started_at_ = 0;
};

// The in-app reward check, for the job thread: CheckCandidate on `source`
// for `robot` in `scratch_dir`; `worker_program` runs the smoke test (empty:
// this executable). Returns CheckResult::ToJson().
nlohmann::json CheckRewardWork(const std::string& source, const std::string& robot,
                               const std::string& scratch_dir, const std::string& worker_program);

// The video export, for the job thread: `PROGRAM render CAND_DIR --out OUT`
// (empty program: this executable), killed when `stop` turns true.
// Returns {"ok", "message", "path", "seconds"}.
nlohmann::json ExportVideoWork(const std::string& program, const std::string& candidate_dir,
                               const std::string& out_path, const std::atomic<bool>& stop);

}  // namespace aro

#endif  // ARO_UI_JOBS_H_
