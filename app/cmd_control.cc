// `aro control RUN ACTION`: steers a run that another process drives (a
// batch `aro run`, `aro resume`, a Slurm job, a workbench on another
// machine sharing the filesystem) through RUN/commands.jsonl. The loop takes
// each command at its next safe point and acknowledges it in events.jsonl;
// this command waits for that acknowledgement and says what it was.
#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <iterator>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "app/command.h"
#include "core/codegen/smoke.h"
#include "core/common/fs.h"
#include "core/run/run_lock.h"
#include "core/run/run_store.h"

namespace aro {
namespace {

struct ControlOptions {
  std::string run;
  std::string action;
  std::vector<std::string> args;
  double wait_s = 30;
  bool replace = false;  // suggestions in place of the judge's
  bool clear = false;    // suggestions: drop the pending ones first
};

const char* kActions[] = {"pause", "resume",      "cancel",  "reward",
                          "task",  "suggestions", "verdict", "status"};

std::string Joined(const std::vector<std::string>& words) {
  std::string out;
  for (const auto& w : words) out += (out.empty() ? "" : " ") + w;
  return out;
}

// the command an action and its arguments ask for, or a usage error
Result<Command> CommandFor(const ControlOptions& o) {
  Command c;
  const size_t n = o.args.size();
  auto no_args = [&](CommandType type) -> Result<Command> {
    if (n != 0) return MakeError(o.action + " takes no argument", ErrorCode::kInvalidInput);
    c.type = type;
    return c;
  };
  if (o.action == "pause") return no_args(CommandType::kPause);
  if (o.action == "resume") return no_args(CommandType::kResume);
  if (o.action == "cancel") return no_args(CommandType::kCancel);
  if (o.action == "reward") {
    if (n != 1) return MakeError("reward takes one FILE (- reads stdin)", ErrorCode::kInvalidInput);
    c.type = CommandType::kReplaceReward;
    if (o.args[0] == "-") {
      c.text.assign(std::istreambuf_iterator<char>(std::cin), std::istreambuf_iterator<char>());
    } else {
      auto code = ReadFile(o.args[0]);
      if (!code) return MakeError(code.error(), ErrorCode::kInvalidInput);
      c.text = *code;
    }
    return c;
  }
  if (o.action == "task") {
    if (n == 0) return MakeError("task takes the new task sentence", ErrorCode::kInvalidInput);
    c.type = CommandType::kEditTask;
    c.text = Joined(o.args);
    return c;
  }
  if (o.action == "suggestions") {
    c.type = CommandType::kEditSuggestions;
    c.lines = o.args;
    c.flag = o.replace;
    c.clear = o.clear;
    return c;
  }
  if (o.action == "verdict") {
    if (n != 1 || (o.args[0] != "accept" && o.args[0] != "reject"))
      return MakeError("verdict takes accept or reject", ErrorCode::kInvalidInput);
    c.type = CommandType::kOverrideVerdict;
    c.flag = o.args[0] == "accept";
    return c;
  }
  return MakeError("unknown action " + o.action, ErrorCode::kInvalidInput);
}

// paused or not, from the event stream of the latest session
bool PausedNow(const RunStore& store) {
  bool paused = false;
  for (const Event& e : store.ReadEvents()) {
    if (e.type == EventType::kPaused) paused = true;
    if (e.type == EventType::kResumed || e.type == EventType::kRunStarted ||
        e.type == EventType::kRunFinished)
      paused = false;
  }
  return paused;
}

int PrintStatus(const RunStore& store, const RunRecord& run) {
  std::string why;
  RunStatus status = store.LiveStatus(run, &why);
  auto holder = RunLock::Holder(store.root());
  std::printf("run:        %s\n", store.root().c_str());
  std::printf("status:     %s%s\n", RunStatusName(status),
              holder && PausedNow(store) ? " (paused)" : "");
  if (holder)
    std::printf("driven by:  %s\n", holder->Describe().c_str());
  else
    std::printf("driven by:  no process (`aro resume %s` continues it)\n", store.root().c_str());
  auto pending = store.ReadCommands(store.DrainedCommandOffset());
  std::printf("pending:    %zu command(s) not yet taken\n", pending.size());
  for (const QueuedCommand& q : pending)
    std::printf("  %s  %-11s %s%s\n", q.id.c_str(),
                q.command ? CommandTypeName(q.command->type) : "?",
                q.command ? ("from " + q.command->origin + " at " + q.command->time).c_str() : "",
                q.command ? "" : q.error.c_str());
  auto acks = store.ReadCommandAcks();
  const size_t shown = std::min<size_t>(acks.size(), 10);
  if (shown > 0) std::printf("latest acknowledgements:\n");
  for (size_t i = acks.size() - shown; i < acks.size(); ++i)
    std::printf("  %s  %-11s %s\n", acks[i].id.c_str(), acks[i].command.c_str(),
                acks[i].taken ? "taken" : ("refused: " + acks[i].reason).c_str());
  return 0;
}

// Screens, compiles and smoke-tests `code` on the run's robot; 0 when it
// passes, else 1 with the check's diagnostics printed.
int RefuseFailingReward(const std::string& code, const std::string& robot) {
  const std::string dir = MakeUniqueTempDir("aro_control_check");
  CheckResult r = CheckCandidate(code, CodeKind::kReward, robot, dir);
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  if (r.ok) return 0;
  std::printf("reward refused before sending: it does not pass its check (%s)\n",
              r.Summary().c_str());
  for (const CodeDiagnostic& d : r.Diagnostics())
    std::printf("  %s:%d:%d: %s: %s\n", d.file.empty() ? "reward.cpp" : d.file.c_str(), d.line,
                d.column, d.severity.c_str(), d.text.c_str());
  return 1;
}

// waits for the acknowledgement of `id` in events from `from` on
std::optional<CommandAck> WaitForAck(const RunStore& store, const std::string& id, uint64_t from,
                                     double wait_s, bool* driver_gone) {
  const auto start = std::chrono::steady_clock::now();
  *driver_gone = false;
  while (true) {
    for (const Event& e : store.ReadEventsFrom(from, &from))
      if (e.type == EventType::kCommandTaken || e.type == EventType::kCommandRefused) {
        CommandAck ack = CommandAck::FromJson(e.data);
        if (ack.id == id) return ack;
      }
    double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (waited >= wait_s) return std::nullopt;
    if (!RunLock::Holder(store.root())) {
      // the loop ended without a word about it (killed): one last look
      for (const Event& e : store.ReadEventsFrom(from, &from))
        if (e.type == EventType::kCommandTaken || e.type == EventType::kCommandRefused)
          if (CommandAck ack = CommandAck::FromJson(e.data); ack.id == id) return ack;
      *driver_gone = true;
      return std::nullopt;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

// what a suggestions command left pending for the next iteration
void PrintPending(const PendingSuggestions& pending) {
  if (pending.lines.empty()) {
    std::printf("pending:    no suggestions of yours (the next iteration gets the judge's)\n");
    return;
  }
  std::printf("pending:    %zu suggestion(s) for the next iteration, %s:\n", pending.lines.size(),
              pending.replace ? "in place of the judge's" : "after the judge's");
  for (const std::string& line : pending.lines) std::printf("  - %s\n", line.c_str());
}

// waits for the command's acknowledgement and says what it was
int ReportOutcome(const ControlOptions& o, const RunStore& store, const std::string& id,
                  uint64_t events_from) {
  bool gone = false;
  auto ack = WaitForAck(store, id, events_from, o.wait_s, &gone);
  const char* what = o.action.c_str();
  if (ack && ack->taken) {
    std::printf("%s %s taken\n", what, id.c_str());
    if (ack->pending) PrintPending(*ack->pending);
    return 0;
  }
  if (ack) {
    std::printf("%s %s refused: %s\n", what, id.c_str(), ack->reason.c_str());
    return 1;
  }
  if (gone)
    std::printf(
        "%s %s: the driving process ended without taking it (killed?); `aro resume %s` "
        "refuses a pause, resume or cancel sent to an earlier loop, and takes an edit\n",
        what, id.c_str(), o.run.c_str());
  else
    std::printf(
        "%s %s not taken within %.0f s: the loop takes commands at its safe points "
        "(between stages and LLM calls, while training); `aro control %s status` shows "
        "it\n",
        what, id.c_str(), o.wait_s, o.run.c_str());
  return 1;
}

int Control(const ControlOptions& o) {
  auto store = RunStore::Open(o.run);
  if (!store) {
    std::fprintf(stderr, "aro control: %s\n", store.error().c_str());
    return 2;
  }
  auto run = store->ReadRun();
  if (o.action == "status") return PrintStatus(*store, *run);
  auto command = CommandFor(o);
  if (!command) {
    std::fprintf(stderr, "aro control: %s\n", command.error().c_str());
    return 2;
  }
  auto holder = RunLock::Holder(store->root());
  if (!holder && IsLoopControl(command->type)) {
    std::fprintf(stderr,
                 "aro control: no process drives %s (status %s): there is nothing to %s. "
                 "Continue it with `aro resume %s`\n",
                 o.run.c_str(), RunStatusName(store->LiveStatus(*run)), o.action.c_str(),
                 o.run.c_str());
    return 2;
  }
  // an edited reward is checked as it is sent: one that fails never waits
  // in the command file to fail an iteration's candidate
  if (command->type == CommandType::kReplaceReward) {
    if (int refused = RefuseFailingReward(command->text, run->config.robot); refused != 0)
      return refused;
  }
  command->origin = "aro control, " + ThisProcessName();
  const uint64_t events_from = store->EventsSize();
  auto sent = store->AppendCommand(*command);
  if (!sent) {
    std::fprintf(stderr, "aro control: %s\n", sent.error().c_str());
    return 3;
  }
  if (!holder) {
    std::printf("%s %s queued: no process drives %s now; the next `aro resume %s` takes it\n",
                o.action.c_str(), sent->id.c_str(), o.run.c_str(), o.run.c_str());
    return 0;
  }
  std::printf("%s %s sent to pid %d on %s\n", o.action.c_str(), sent->id.c_str(), holder->pid,
              holder->host.c_str());
  if (o.wait_s <= 0) return 0;
  return ReportOutcome(o, *store, sent->id, events_from);
}

void SetUpControl(CLI::App& root, CommandContext& context) {
  auto* o = new ControlOptions();
  auto* cmd = root.add_subcommand(
      "control", "Pause, resume, cancel or edit a run another process drives (command file)");
  cmd->add_option("run", o->run, "Run directory")->required();
  cmd->add_option("action", o->action,
                  "pause | resume | cancel | reward FILE | task TEXT | suggestions [TEXT...] | "
                  "verdict accept|reject | status")
      ->required()
      ->check(CLI::IsMember(std::vector<std::string>(std::begin(kActions), std::end(kActions))));
  cmd->add_option("args", o->args,
                  "reward: a file of reward code (- for stdin); task: the new sentence; "
                  "suggestions: one argument per suggestion, added to those pending (none: "
                  "clear them); verdict: accept or reject");
  cmd->add_flag("--replace", o->replace,
                "suggestions: use the pending ones in place of the judge's (default: after "
                "them; stays so until --clear)");
  cmd->add_flag("--clear", o->clear,
                "suggestions: drop the pending ones first (with no TEXT: just drop them)");
  cmd->add_option("--wait", o->wait_s,
                  "Seconds to wait for the loop to take or refuse the command (0: do not wait)")
      ->capture_default_str();
  cmd->footer(
      "Commands go into RUN/commands.jsonl; the loop takes each at its next safe point and "
      "acknowledges it in RUN/events.jsonl (command_taken or command_refused, with the reason). "
      "pause, resume and cancel need a process driving the run; edits (reward for the next "
      "candidate, task, suggestions, verdict override) sent while none does wait for the next "
      "`aro resume`.\n"
      "Exit code: 0 taken (or queued for the next resume; status printed), 1 refused or not "
      "taken within --wait, 2 usage error, not a run, or nothing drives it, 3 cannot write.");
  cmd->callback([&context, o] { context.exit_code = Control(*o); });
}

ARO_REGISTER_COMMAND(24, SetUpControl);

}  // namespace
}  // namespace aro
