// [SECTION] commands
// [SECTION] a worker as a Slurm job
// [SECTION] the launcher
// [SECTION] the job on the node
#include "core/loop/slurm.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <spdlog/spdlog.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "core/common/fs.h"
#include "core/common/paths.h"
#include "core/loop/workers.h"

extern char** environ;

namespace aro {

namespace fs = std::filesystem;

//-----------------------------------------------------------------------------
// [SECTION] commands
//-----------------------------------------------------------------------------

CommandOutput RunCommand(const std::vector<std::string>& argv) {
  CommandOutput result;
  int out[2];
  if (argv.empty() || pipe2(out, O_CLOEXEC) != 0) return result;
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, out[1], 1);
  posix_spawn_file_actions_adddup2(&actions, out[1], 2);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  std::vector<std::string> args = argv;
  std::vector<char*> ptrs;
  for (auto& a : args) ptrs.push_back(a.data());
  ptrs.push_back(nullptr);
  pid_t pid = -1;
  int err = posix_spawnp(&pid, ptrs[0], &actions, nullptr, ptrs.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  close(out[1]);
  if (err != 0) {
    close(out[0]);
    result.out = argv[0] + ": " + std::strerror(err);
    return result;
  }
  char buf[4096];
  for (ssize_t r; (r = read(out[0], buf, sizeof(buf))) != 0;) {
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) break;
    result.out.append(buf, static_cast<size_t>(r));
  }
  close(out[0]);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  result.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return result;
}

namespace {

std::string Trim(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  size_t start = 0;
  while (start < s.size() && std::isspace(static_cast<unsigned char>(s[start]))) ++start;
  return s.substr(start);
}

// 'text' for /bin/sh
std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (char ch : s) out += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return out + "'";
}

void SleepMs(int ms) {
  struct timespec ts {
    ms / 1000, (ms % 1000) * 1000000L
  };
  nanosleep(&ts, nullptr);
}

// states in which a job still holds (or waits for) its resources
bool InQueue(const std::string& state) {
  static const std::set<std::string> active = {
      "PENDING",      "RUNNING",     "SUSPENDED", "COMPLETING", "CONFIGURING", "REQUEUED",
      "REQUEUE_HOLD", "REQUEUE_FED", "RESIZING",  "SIGNALING",  "STAGE_OUT",   "STOPPED"};
  return active.count(state) > 0;
}

// endings that are the cluster's doing, not the worker's: worth a resubmit
bool LostToCluster(const std::string& state) {
  return state == "NODE_FAIL" || state == "PREEMPTED" || state == "TIMEOUT" ||
         state == "BOOT_FAIL" || state == "DEADLINE" || state == "OUT_OF_MEMORY";
}

// The state and reason `squeue` gives; state "" when the job left the
// queue, "?" when Slurm did not answer (the controller busy or restarting:
// ask again later, the job may well run on)
std::pair<std::string, std::string> QueueState(const std::string& job_id) {
  CommandOutput q = RunCommand({"squeue", "-h", "-j", job_id, "-o", "%T|%r"});
  if (q.code != 0) {
    if (q.out.find("Invalid job id") != std::string::npos) return {"", ""};
    return {"?", Trim(q.out)};
  }
  std::string line = Trim(q.out.substr(0, q.out.find('\n')));
  size_t bar = line.find('|');
  if (bar == std::string::npos) return {line, ""};
  return {line.substr(0, bar), line.substr(bar + 1)};
}

}  // namespace

SlurmJobInfo ParseScontrolJob(const std::string& text) {
  SlurmJobInfo info;
  std::istringstream in(text);
  for (std::string field; in >> field;) {
    size_t eq = field.find('=');
    if (eq == std::string::npos) continue;
    std::string key = field.substr(0, eq), value = field.substr(eq + 1);
    if (key == "JobState")
      info.state = value;
    else if (key == "Reason")
      info.reason = value;
    else if (key == "NodeList")
      info.node = value;
    else if (key == "ExitCode") {
      size_t colon = value.find(':');
      info.exit_code = std::atoi(value.substr(0, colon).c_str());
      if (colon != std::string::npos) info.exit_signal = std::atoi(value.substr(colon + 1).c_str());
    }
  }
  return info;
}

std::vector<std::string> SbatchArguments(const SlurmJobRequest& r, const SlurmSettings& s) {
  std::vector<std::string> a = {"sbatch", "--parsable", "--job-name=" + r.name,
                                "--cpus-per-task=" + std::to_string(r.cpus)};
  if (r.memory_mb > 0) a.push_back("--mem=" + std::to_string(r.memory_mb));
  if (r.time_minutes > 0) a.push_back("--time=" + std::to_string(r.time_minutes));
  if (!r.dir.empty()) {
    a.push_back("--chdir=" + r.dir);
    a.push_back("--output=" + r.dir + "/slurm-%j.out");
    a.push_back("--error=" + r.dir + "/slurm-%j.err");
  }
  // the loop resubmits lost jobs itself, from the checkpoint, under a new id
  a.push_back("--no-requeue");
  if (!r.comment.empty()) a.push_back("--comment=" + r.comment);
  if (!s.partition.empty()) a.push_back("--partition=" + s.partition);
  if (!s.account.empty()) a.push_back("--account=" + s.account);
  if (!s.qos.empty()) a.push_back("--qos=" + s.qos);
  // last: sbatch takes the last of a repeated option, so these override ours
  for (const auto& extra : s.sbatch_args) a.push_back(extra);
  return a;
}

namespace {

// "123" or "123;cluster" from sbatch --parsable
Result<std::string> Submit(std::vector<std::string> argv, const std::string& script) {
  argv.push_back(script);
  CommandOutput out = RunCommand(argv);
  std::string first = Trim(out.out.substr(0, out.out.find('\n')));
  std::string id = first.substr(0, first.find(';'));
  if (out.code != 0 || id.empty() || id.find_first_not_of("0123456789") != std::string::npos)
    return MakeError("sbatch failed" + (out.out.empty() ? "" : ": " + Trim(out.out)));
  return id;
}

// a short, readable job name: aro-RUN-i00-c01-train
std::string JobName(const std::string& run_dir, const std::string& dir, const std::string& work) {
  std::string run = fs::path(run_dir).filename().string().substr(0, 40);
  std::string where;
  std::error_code ec;
  fs::path rel = fs::relative(dir, run_dir, ec);
  if (!ec && !rel.empty() && rel.native()[0] != '.') {
    for (const auto& part : rel) {
      std::string p = part.string();
      if (p.rfind("iter_", 0) == 0)
        where += "-i" + p.substr(5);
      else if (p.rfind("cand_", 0) == 0)
        where += "-c" + p.substr(5);
    }
  }
  return "aro-" + run + where + "-" + work;
}

// The folder of a worker's files: its sandbox folder, its working folder,
// or (rendering) the folder of the video it writes.
std::string JobDir(const WorkerSpec& spec) {
  if (spec.sandbox && !spec.sandbox_options.writable_dir.empty())
    return spec.sandbox_options.writable_dir;
  if (!spec.cwd.empty()) return fs::absolute(spec.cwd).string();
  for (size_t i = 0; i + 1 < spec.args.size(); ++i)
    if (spec.args[i] == "--out") return fs::absolute(spec.args[i + 1]).parent_path().string();
  return "";
}

// The spec as the job reads it: relative paths made absolute (the job
// runs in the worker's folder, not the loop's).
nlohmann::json JobSpecJson(const WorkerSpec& spec) {
  nlohmann::json env = nlohmann::json::array();
  for (const auto& [k, v] : spec.env) env.push_back({k, v});
  std::vector<std::string> args = spec.args;
  for (size_t i = 0; i < args.size(); ++i) {
    const bool path_arg = (i > 0 && (args[i - 1] == "--out" || args[i - 1] == "--keyframes" ||
                                     args[i - 1] == "--dir")) ||
                          (i == 1 && args[0] == "render");
    if (path_arg && !args[i].empty()) args[i] = fs::absolute(args[i]).string();
  }
  return {{"program", spec.program},
          {"args", args},
          {"env", env},
          {"sandbox", spec.sandbox},
          {"sandbox_options", spec.sandbox_options.ToJson()},
          {"timeout_s", spec.timeout_s},
          {"stderr_lines", spec.stderr_lines}};
}

//-----------------------------------------------------------------------------
// [SECTION] a worker as a Slurm job
//-----------------------------------------------------------------------------

// Lines appended to a file since the last read.
class FileTail {
 public:
  void Reset(std::string path) {
    path_ = std::move(path);
    offset_ = 0;
    partial_.clear();
  }
  // the complete lines that are new; with `final`, a last unfinished one too
  std::vector<std::string> Read(bool final = false) {
    std::vector<std::string> lines;
    std::ifstream in(path_, std::ios::binary);
    if (in) {
      in.seekg(static_cast<std::streamoff>(offset_));
      std::string chunk((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      offset_ += chunk.size();
      partial_ += chunk;
    }
    size_t start = 0;
    for (size_t nl; (nl = partial_.find('\n', start)) != std::string::npos; start = nl + 1)
      lines.push_back(partial_.substr(start, nl - start));
    partial_.erase(0, start);
    if (final && !partial_.empty()) lines.push_back(std::move(partial_)), partial_.clear();
    return lines;
  }

 private:
  std::string path_;
  size_t offset_ = 0;
  std::string partial_;
};

class SlurmWorker : public RunningWorker {
 public:
  SlurmWorker(std::vector<std::string> sbatch, std::string script, std::string dir, int retries,
              Worker::MessageCallback on_message, int stderr_lines)
      : sbatch_(std::move(sbatch)),
        script_(std::move(script)),
        dir_(std::move(dir)),
        retries_left_(retries),
        on_message_(std::move(on_message)),
        stderr_lines_(std::max(1, stderr_lines)) {}
  ~SlurmWorker() override {
    if (!finished_ && !job_id_.empty()) RunCommand({"scancel", job_id_});
  }

  Status SubmitJob() {
    auto id = Submit(sbatch_, script_);
    if (!id) return Status(MakeError(id.error()));
    job_id_ = *id;
    ++submission_;
    start_ = MonotonicSeconds();
    out_.Reset(dir_ + "/slurm-" + job_id_ + ".out");
    err_.Reset(dir_ + "/slurm-" + job_id_ + ".err");
    state_.clear();
    last_check_ = -1e9;
    held_ = suspended_ = stop_signalled_ = false;
    term_sent_ = 0;
    SetState("PENDING", "submitted");
    return Status::Ok();
  }

  bool Poll(int timeout_ms) override {
    if (finished_) return false;
    const double until = MonotonicSeconds() + std::max(0, timeout_ms) / 1000.0;
    do {
      Step();
      if (finished_) return false;
      int left = static_cast<int>((until - MonotonicSeconds()) * 1000);
      if (left > 0) SleepMs(std::min(left, 20));
    } while (MonotonicSeconds() < until);
    return !finished_;
  }

  const WorkerExit& Wait() override {
    while (Poll(200)) {
    }
    return exit_;
  }

  void Terminate() override {
    if (finished_) return;
    stop_requested_ = true;
    // a job that waits has nothing to save: it leaves the queue
    if (state_ == "PENDING") {
      RunCommand({"scancel", job_id_});
      return;
    }
    SignalTerm();
  }

  void Kill() override {
    if (finished_) return;
    killed_ = stop_requested_ = true;
    RunCommand({"scancel", job_id_});
  }

  void Pause() override {
    if (finished_ || paused_) return;
    paused_ = true;
    if (state_ == "PENDING") {
      held_ = RunCommand({"scontrol", "hold", job_id_}).code == 0;
      return;
    }
    // suspend is an operator's right on many clusters; a user may signal
    suspended_ = RunCommand({"scontrol", "suspend", job_id_}).code == 0;
    if (!suspended_)
      stop_signalled_ = RunCommand({"scancel", "--full", "--signal=STOP", job_id_}).code == 0;
  }

  void Resume() override {
    if (finished_ || !paused_) return;
    paused_ = false;
    if (held_) RunCommand({"scontrol", "release", job_id_});
    if (suspended_) RunCommand({"scontrol", "resume", job_id_});
    if (stop_signalled_) RunCommand({"scancel", "--full", "--signal=CONT", job_id_});
    held_ = suspended_ = stop_signalled_ = false;
  }

  bool running() const override { return !finished_; }
  const WorkerExit& exit() const override { return exit_; }
  const std::vector<nlohmann::json>& messages() const override { return messages_; }
  void SetStateCallback(StateCallback on_state) override {
    on_state_ = std::move(on_state);
    if (on_state_ && !state_.empty()) on_state_(CurrentState());
  }

 private:
  State CurrentState() const { return {"slurm", job_id_, state_, reason_, submission_}; }

  // SIGTERM to the job's main process (the wrapper passes it on). slurmd
  // drops a signal that comes while it still resumes a suspended step, so
  // Step sends it again until the job ends.
  void SignalTerm() {
    term_sent_ = MonotonicSeconds();
    RunCommand({"scancel", "--batch", "--signal=TERM", job_id_});
  }

  void SetState(const std::string& state, const std::string& reason) {
    // a reason that only goes away ("submitted", then none) is no news
    if (state == state_ && (reason == reason_ || reason.empty())) return;
    state_ = state;
    reason_ = reason;
    if (on_state_) on_state_(CurrentState());
  }

  std::string ExitFile() const { return dir_ + "/slurm-" + job_id_ + ".exit.json"; }

  void ReadOutput(bool final) {
    for (const std::string& line : out_.Read(final)) {
      nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
      if (j.is_discarded() || !j.is_object()) j = {{"type", "text"}, {"text", line}};
      messages_.push_back(j);
      if (on_message_) on_message_(j);
    }
    for (std::string& line : err_.Read(final)) {
      tail_.push_back(std::move(line));
      while (static_cast<int>(tail_.size()) > stderr_lines_) tail_.pop_front();
    }
  }

  void Step() {
    ReadOutput(false);
    if (FileExists(ExitFile())) return EndedWithRecord();
    const double now = MonotonicSeconds();
    if (stop_requested_ && !killed_ && term_sent_ > 0 && now - term_sent_ > 3 && !paused_)
      SignalTerm();
    // a waiting job is checked more often: its start is what the user waits for
    if (now - last_check_ < (state_ == "PENDING" ? 0.25 : 1.0)) return;
    last_check_ = now;
    auto [state, reason] = QueueState(job_id_);
    if (state == "?") return;
    if (!state.empty() && InQueue(state)) {
      SetState(state, reason == "None" ? "" : reason);
      return;
    }
    // gone: the exit record may have landed after the first look
    ReadOutput(false);
    if (FileExists(ExitFile())) return EndedWithRecord();
    EndedWithoutRecord();
  }

  // The wrapper on the node wrote how the worker ended.
  void EndedWithRecord() {
    auto j = ReadJson(ExitFile());
    ReadOutput(true);
    WorkerExit exit = WorkerExit::FromJson(j ? *j : nlohmann::json());
    if (exit.stderr_tail.empty()) exit.stderr_tail.assign(tail_.begin(), tail_.end());
    // stopped from outside the loop (preemption, the time limit) or killed
    // on the node: the checkpoint lets a resubmitted job go on
    const bool lost = !stop_requested_ && !exit.timed_out &&
                      ((exit.exited && exit.exit_code == kTrainStoppedExit) ||
                       exit.signal == SIGKILL || exit.signal == SIGTERM);
    SetState("COMPLETED", "");
    const std::string why =
        exit.signal == SIGKILL ? "its worker was killed by SIGKILL"
        : exit.signal == SIGTERM
            ? "its worker got a SIGTERM the loop did not send"
            : "its worker was stopped by a SIGTERM the loop did not send "
              "(preemption, a node going down, the time limit) and checkpointed";
    if (lost && Resubmit(why)) return;
    Finish(std::move(exit));
  }

  // The job left the queue without an exit record: the wrapper never ran
  // or was killed; scontrol says how (while it remembers the job).
  void EndedWithoutRecord() {
    SlurmJobInfo info =
        ParseScontrolJob(RunCommand({"scontrol", "show", "job", "-o", job_id_}).out);
    ReadOutput(true);
    const std::string state = info.state.empty() ? "ENDED" : info.state;
    SetState(state, info.reason == "None" ? "" : info.reason);
    WorkerExit exit;
    exit.seconds = MonotonicSeconds() - start_;
    exit.killed = killed_;
    exit.stderr_tail.assign(tail_.begin(), tail_.end());
    if (info.exit_signal != 0) {
      exit.signal = info.exit_signal;
      exit.signal_name = SignalName(info.exit_signal);
    } else if (!info.state.empty()) {
      exit.exited = true;
      exit.exit_code = info.exit_code;
      if (exit.exit_code == 0 && state != "COMPLETED") exit.exit_code = 1;
    }
    std::string what = fmt::format("Slurm job {} ended {}", job_id_, state);
    if (!info.reason.empty() && info.reason != "None") what += " (" + info.reason + ")";
    if (info.exit_signal != 0)
      what += " by " + exit.signal_name;
    else if (info.exit_code != 0)
      what += fmt::format(" with exit code {}", info.exit_code);
    if (!info.node.empty() && info.node != "(null)") what += " on " + info.node;
    what += " without an exit record; see " + dir_ + "/slurm-" + job_id_ + ".err";
    if (state == "FAILED" && info.exit_signal == 0)
      what += " (can the node run the worker and write this folder?)";
    exit.scheduler = what;
    const bool lost = !stop_requested_ && (LostToCluster(state) || info.exit_signal != 0);
    if (lost && Resubmit(what)) return;
    Finish(std::move(exit));
  }

  // true when a new job took over
  bool Resubmit(const std::string& why) {
    if (retries_left_ <= 0) return false;
    --retries_left_;
    spdlog::warn(
        "Slurm job {} of {} was lost ({}); resubmitting, to resume from its checkpoint "
        "({} more retr{} left)",
        job_id_, dir_, why, retries_left_, retries_left_ == 1 ? "y" : "ies");
    const bool was_paused = paused_;
    paused_ = false;
    if (Status s = SubmitJob(); !s) {
      spdlog::warn("resubmitting {}: {}", script_, s.error());
      return false;
    }
    if (was_paused) Pause();
    return true;
  }

  void Finish(WorkerExit exit) {
    exit.killed = exit.killed || killed_;
    exit_ = std::move(exit);
    finished_ = true;
  }

  std::vector<std::string> sbatch_;
  std::string script_, dir_;
  int retries_left_;
  Worker::MessageCallback on_message_;
  StateCallback on_state_;
  int stderr_lines_;
  std::string job_id_, state_, reason_;
  int submission_ = 0;
  double start_ = 0, last_check_ = -1e9, term_sent_ = 0;
  FileTail out_, err_;
  std::deque<std::string> tail_;
  std::vector<nlohmann::json> messages_;
  WorkerExit exit_;
  bool finished_ = false, stop_requested_ = false, killed_ = false;
  bool paused_ = false, held_ = false, suspended_ = false, stop_signalled_ = false;
};

// Waits for a job to leave the queue; its scontrol record, or an error
// after `timeout_s`.
Result<SlurmJobInfo> WaitForJob(const std::string& job_id, double timeout_s) {
  const double deadline = MonotonicSeconds() + timeout_s;
  while (MonotonicSeconds() < deadline) {
    auto [state, reason] = QueueState(job_id);
    if (state != "?" && (state.empty() || !InQueue(state) || state == "COMPLETING")) {
      SlurmJobInfo info =
          ParseScontrolJob(RunCommand({"scontrol", "show", "job", "-o", job_id}).out);
      if (info.state != "COMPLETING") return info;
    }
    SleepMs(100);
  }
  return MakeError(fmt::format("Slurm job {} did not finish within {:.0f} s", job_id, timeout_s));
}

}  // namespace

//-----------------------------------------------------------------------------
// [SECTION] the launcher
//-----------------------------------------------------------------------------

SlurmLauncher::SlurmLauncher(SlurmSettings settings, std::string run_dir)
    : settings_(std::move(settings)), run_dir_(fs::absolute(run_dir).lexically_normal().string()) {
  while (run_dir_.size() > 1 && run_dir_.back() == '/') run_dir_.pop_back();
}

Result<std::unique_ptr<Worker>> SlurmLauncher::Launch(WorkerSpec, Worker::MessageCallback) {
  return MakeError("the Slurm backend runs workers as jobs, not as local children");
}

Result<std::unique_ptr<RunningWorker>> SlurmLauncher::Start(WorkerSpec spec,
                                                            Worker::MessageCallback on_message) {
  if (spec.entry) return MakeError("the Slurm backend cannot run a function in a job");
  const std::string dir = JobDir(spec);
  if (dir.empty())
    return MakeError("a Slurm job needs a folder for its files (no --out, sandbox or cwd)");
  if (Status s = MakeDirs(dir); !s) return MakeError(s.error());
  const std::string work = spec.args.empty() ? "worker" : spec.args[0];
  const std::string spec_file = dir + "/slurm-" + work + ".json";
  const std::string script = dir + "/slurm-" + work + ".sh";
  std::string worker = settings_.worker.empty() ? WorkerProgram() : settings_.worker;
  if (settings_.worker.empty() && !FileExists(worker))
    return MakeError("the worker executable " + worker +
                     " is missing (build the aro_worker target)");
  // named in the spec: on the node $ARO_EXE (tests) must not pick the program
  if (spec.program.empty()) spec.program = worker;
  if (Status s = WriteJsonAtomic(spec_file, JobSpecJson(spec)); !s) return MakeError(s.error());
  // the job's first act: a node that cannot see the folder fails here, loudly
  const std::string text = "#!/bin/sh\n# an ARO Workbench worker (core/loop/slurm.h)\nexec " +
                           ShellQuote(worker) + " job " + ShellQuote(spec_file) + "\n";
  if (Status s = WriteFileAtomic(script, text); !s) return MakeError(s.error());

  SlurmJobRequest request;
  request.name = JobName(run_dir_, dir, work);
  request.dir = dir;
  // RLIMIT_AS is what the worker may use; an unsandboxed one (rendering)
  // gets the sandbox's default
  request.memory_mb = spec.sandbox ? spec.sandbox_options.memory_mb : SandboxOptions().memory_mb;
  if (request.memory_mb <= 0) request.memory_mb = SandboxOptions().memory_mb;
  // the worker's own wall clock ends it first; Slurm's limit is the backstop
  if (spec.timeout_s > 0)
    request.time_minutes = static_cast<int>(std::ceil((spec.timeout_s * 1.1 + 120) / 60));
  request.comment = "aro:" + run_dir_;
  auto job =
      std::make_unique<SlurmWorker>(SbatchArguments(request, settings_), script, dir,
                                    settings_.retries, std::move(on_message), spec.stderr_lines);
  if (Status s = job->SubmitJob(); !s) return MakeError(s.error());
  return std::unique_ptr<RunningWorker>(std::move(job));
}

Status SlurmLauncher::Prepare() {
  CommandOutput version = RunCommand({"sinfo", "-h", "-o", "%P %a"});
  if (version.code != 0)
    return MakeError("the Slurm backend needs a working Slurm (sinfo failed: " + Trim(version.out) +
                     "); for a local one: scripts/slurm-local start");
  // jobs of this run that a killed session left behind must not write on
  // beside the new ones
  CommandOutput mine = RunCommand({"squeue", "-h", "--me", "-o", "%i|%k"});
  std::vector<std::string> stale;
  std::istringstream lines(mine.out);
  for (std::string line; std::getline(lines, line);) {
    size_t bar = line.find('|');
    if (bar != std::string::npos && Trim(line.substr(bar + 1)) == "aro:" + run_dir_)
      stale.push_back(Trim(line.substr(0, bar)));
  }
  for (const auto& id : stale) {
    spdlog::info("cancelling Slurm job {} of an earlier session of this run", id);
    RunCommand({"scancel", id});
  }
  for (const auto& id : stale) (void)WaitForJob(id, 60);

  // a small job that must see the run directory: read run.json, write the folder
  SlurmJobRequest probe;
  probe.name = JobName(run_dir_, run_dir_, "check");
  probe.memory_mb = 64;
  probe.time_minutes = 2;
  std::vector<std::string> argv = SbatchArguments(probe, settings_);
  for (const char* a : {"--chdir=/", "--output=/dev/null", "--error=/dev/null"})
    argv.insert(argv.begin() + 2, a);
  const std::string check =
      "test -r " + ShellQuote(run_dir_ + "/run.json") + " && test -w " + ShellQuote(run_dir_);
  argv.push_back("--wrap=" + check);
  CommandOutput out = RunCommand(argv);
  std::string id = Trim(out.out.substr(0, out.out.find(';')));
  if (out.code != 0 || id.empty() || id.find_first_not_of("0123456789") != std::string::npos)
    return MakeError(
        "sbatch refused the job that checks the run directory (with this run's "
        "partition, account, QOS and sbatch arguments): " +
        Trim(out.out));
  auto info = WaitForJob(id, 300);
  if (!info) {
    RunCommand({"scancel", id});
    return MakeError(info.error() + ": the check that jobs see the run directory did not run");
  }
  if (info->state != "COMPLETED" || info->exit_code != 0)
    return MakeError(
        fmt::format("a Slurm job on {} cannot see the run directory {} (the check job {} ended "
                    "{}): put the run "
                    "on storage every node shares (--out on a shared filesystem; docs/cluster.md)",
                    info->node.empty() ? "its node" : info->node, run_dir_, id,
                    info->state.empty() ? "?" : info->state));
  return Status::Ok();
}

//-----------------------------------------------------------------------------
// [SECTION] the job on the node
//-----------------------------------------------------------------------------

namespace {

std::atomic<bool> g_job_stop{false};
void OnJobStop(int) { g_job_stop.store(true); }

}  // namespace

int RunSlurmJob(const std::string& spec_file) {
  auto j = ReadJson(spec_file);
  if (!j) {
    std::fprintf(stderr, "aro_worker job: %s (is the run on storage this node shares?)\n",
                 j.error().c_str());
    return 2;
  }
  WorkerSpec spec;
  spec.program = j->value("program", "");
  if (spec.program.empty()) {
    std::fprintf(stderr, "aro_worker job: %s names no program\n", spec_file.c_str());
    return 2;
  }
  spec.args = j->value("args", std::vector<std::string>{});
  for (const auto& kv : j->value("env", nlohmann::json::array()))
    if (kv.is_array() && kv.size() == 2)
      spec.env.emplace_back(kv[0].get<std::string>(), kv[1].get<std::string>());
  spec.sandbox = j->value("sandbox", false);
  if (j->contains("sandbox_options"))
    spec.sandbox_options = SandboxOptions::FromJson((*j)["sandbox_options"]);
  spec.timeout_s = j->value("timeout_s", 0.0);
  spec.stderr_lines = j->value("stderr_lines", 40);
  spec.on_stderr = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };
  // SIGTERM (scancel --signal=TERM, preemption, the time limit) goes on to
  // the worker, which checkpoints and exits
  struct sigaction stop {};
  stop.sa_handler = OnJobStop;
  sigemptyset(&stop.sa_mask);
  sigaction(SIGTERM, &stop, nullptr);
  auto worker = Worker::Start(std::move(spec), [](const nlohmann::json& m) {
    std::fprintf(stdout, "%s\n",
                 m.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
    std::fflush(stdout);
  });
  const char* job_id = std::getenv("SLURM_JOB_ID");
  const std::string exit_file = fs::path(spec_file).parent_path().string() + "/slurm-" +
                                (job_id ? job_id : "0") + ".exit.json";
  if (!worker) {
    std::fprintf(stderr, "aro_worker job: %s\n", worker.error().c_str());
    WorkerExit failed;
    failed.exited = true;
    failed.exit_code = 125;
    failed.stderr_tail = {worker.error()};
    // without the exit record the loop sees the job end unexplained and
    // resubmits it; the job's output file says why
    if (Status s = WriteJsonAtomic(exit_file, failed.ToJson()); !s)
      std::fprintf(stderr, "aro_worker job: %s\n", s.error().c_str());
    return 125;
  }
  while ((*worker)->Poll(100)) {
    if (g_job_stop.exchange(false)) (*worker)->Terminate();
  }
  const WorkerExit& exit = (*worker)->exit();
  std::fflush(stdout);
  std::fflush(stderr);
  if (Status s = WriteJsonAtomic(exit_file, exit.ToJson()); !s) {
    std::fprintf(stderr, "aro_worker job: %s\n", s.error().c_str());
    return 125;
  }
  if (exit.ok()) return 0;
  return exit.exited ? exit.exit_code : 128 + exit.signal;
}

}  // namespace aro
