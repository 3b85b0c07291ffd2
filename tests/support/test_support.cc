#include "tests/support/test_support.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>
#include <utility>

#include "core/common/mujoco_handlers.h"

namespace aro::testing {
namespace {

struct Message {
  MujocoMessageKind kind;
  std::string text;
  std::string test;  // the test running when it arrived; empty: none
};

// what the handlers record; never destroyed, since a late thread may still
// warn while the process exits
struct GuardState {
  std::mutex mutex;
  std::vector<Message> unexpected;
  bool expecting = false;
  MujocoMessageKind expect_kind = MujocoMessageKind::kWarning;
  std::string expect_substring;
  std::vector<std::string> expected;
  // the product's handlers, and the process that installed ours: a forked
  // worker child keeps the product's behaviour (an error ends it, exit 3)
  void (*product_warning)(const char*) = nullptr;
  void (*product_error)(const char*) = nullptr;
  pid_t pid = 0;
};

GuardState& State() {
  static auto* state = new GuardState();
  return *state;
}

const char* KindName(MujocoMessageKind kind) {
  return kind == MujocoMessageKind::kWarning ? "warning" : "error";
}

std::string CurrentTestName() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  if (info == nullptr) return "";
  return std::string(info->test_suite_name()) + "." + info->name();
}

// keeps the message for the guard or for the end of the test; true if a
// guard expected it
bool Record(MujocoMessageKind kind, const char* text) {
  GuardState& s = State();
  std::lock_guard<std::mutex> lock(s.mutex);
  if (s.expecting && s.expect_kind == kind &&
      std::string(text).find(s.expect_substring) != std::string::npos) {
    s.expected.emplace_back(text);
    return true;
  }
  s.unexpected.push_back({kind, text, CurrentTestName()});
  return false;
}

// C callbacks: nothing here may throw
void OnWarning(const char* msg) noexcept {
  GuardState& s = State();
  if (getpid() == s.pid) {
    try {
      Record(MujocoMessageKind::kWarning, msg);
    } catch (...) {
    }
  }
  // the product's handler still logs and counts it
  if (s.product_warning != nullptr) s.product_warning(msg);
}

void OnError(const char* msg) noexcept {
  GuardState& s = State();
  if (getpid() != s.pid) {
    if (s.product_error != nullptr) s.product_error(msg);
    _exit(3);
  }
  bool expected = false;
  try {
    expected = Record(MujocoMessageKind::kError, msg);
  } catch (...) {
  }
  // printed now in case MuJoCo crashes after this returns
  if (!expected) std::fprintf(stderr, "unexpected MuJoCo error: %s\n", msg);
}

// fails each test with the messages that no guard expected
class MujocoMessageListener : public ::testing::EmptyTestEventListener {
 public:
  void OnTestEnd(const ::testing::TestInfo& info) override {
    std::string name = std::string(info.test_suite_name()) + "." + info.name();
    std::vector<Message> messages;
    {
      GuardState& s = State();
      std::lock_guard<std::mutex> lock(s.mutex);
      messages.swap(s.unexpected);
    }
    // gtest calls OnTestEnd listeners in reverse order, so this runs before
    // the result printer and the failure belongs to this test
    for (const Message& m : messages) {
      std::string when;
      if (m.test.empty())
        when = " (arrived between tests)";
      else if (m.test != name)
        when = " (arrived during " + m.test + ")";
      ADD_FAILURE() << "MuJoCo " << KindName(m.kind) << ": " << m.text << when;
    }
  }
};

}  // namespace

void InstallMujocoGuard() {
  if (!InstallMujocoHandlers()) std::exit(3);
  GuardState& s = State();
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    if (s.pid != 0) return;
    s.product_warning = mju_user_warning;
    s.product_error = mju_user_error;
    s.pid = getpid();
  }
  mju_user_warning = OnWarning;
  mju_user_error = OnError;
  ::testing::UnitTest::GetInstance()->listeners().Append(new MujocoMessageListener);
}

ExpectMujocoMessage::ExpectMujocoMessage(MujocoMessageKind kind, std::string substring)
    : kind_(kind), substring_(std::move(substring)) {
  GuardState& s = State();
  std::lock_guard<std::mutex> lock(s.mutex);
  if (s.expecting) {
    ADD_FAILURE() << "ExpectMujocoMessage guards do not nest";
    return;
  }
  active_ = true;
  s.expecting = true;
  s.expect_kind = kind_;
  s.expect_substring = substring_;
  s.expected.clear();
}

ExpectMujocoMessage::~ExpectMujocoMessage() {
  if (!active_) return;
  std::vector<std::string> got;
  {
    GuardState& s = State();
    std::lock_guard<std::mutex> lock(s.mutex);
    s.expecting = false;
    got.swap(s.expected);
  }
  if (State().pid == 0) {
    ADD_FAILURE() << "ExpectMujocoMessage without InstallMujocoGuard() in main";
  } else if (got.empty()) {
    ADD_FAILURE() << "expected a MuJoCo " << KindName(kind_) << " containing \"" << substring_
                  << "\"; none came";
  }
}

std::vector<std::string> ExpectMujocoMessage::messages() const {
  GuardState& s = State();
  std::lock_guard<std::mutex> lock(s.mutex);
  return s.expected;
}

const char kPointMassXml[] = R"(
<mujoco model="point_mass">
  <option timestep="0.02"/>
  <worldbody>
    <body name="mass">
      <joint name="x" type="slide" axis="1 0 0" damping="1"/>
      <geom type="sphere" size="0.05" mass="1"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="x" ctrlrange="-1 1" ctrllimited="true" gear="2"/>
  </actuator>
</mujoco>
)";

mjModel* LoadModelFromString(const std::string& xml) {
  std::string dir = MakeTempDir("aro_model");
  std::string path = dir + "/model.xml";
  std::ofstream(path) << xml;
  char err[1000] = "";
  mjModel* m = mj_loadXML(path.c_str(), nullptr, err, sizeof(err));
  std::filesystem::remove_all(dir);
  if (!m) {
    ADD_FAILURE() << "MJCF did not compile: " << err;
  } else if (err[0] != '\0') {
    // the compiler's warning never reaches mju_user_warning
    OnWarning((std::string("compiler: ") + err).c_str());
  }
  return m;
}

std::string MakeTempDir(const std::string& prefix) {
  std::string tmpl = (std::filesystem::temp_directory_path() / (prefix + "_XXXXXX")).string();
  char* made = mkdtemp(tmpl.data());
  return made ? std::string(made) : std::string();
}

bool WaitFor(const std::function<bool()>& done, double timeout_s) {
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!done()) {
    if (std::chrono::steady_clock::now() >= deadline) return done();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

namespace {

// "pid (comm) S ppid ...": the fields after the command name, which may
// itself hold spaces and parentheses
std::vector<std::string> StatFields(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(in, line)) return {};
  const size_t close = line.rfind(')');
  if (close == std::string::npos) return {};
  std::istringstream rest(line.substr(close + 1));
  std::vector<std::string> fields;
  for (std::string f; rest >> f;) fields.push_back(f);
  return fields;
}

}  // namespace

std::vector<pid_t> ChildProcesses(pid_t parent) {
  std::vector<pid_t> children;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator("/proc", ec)) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name.find_first_not_of("0123456789") != std::string::npos) continue;
    const pid_t pid = static_cast<pid_t>(std::stol(name));
    const std::vector<std::string> f = StatFields(pid);
    if (f.size() > 1 && std::stol(f[1]) == parent && f[0] != "Z") children.push_back(pid);
  }
  return children;
}

char ProcessState(pid_t pid) {
  const std::vector<std::string> f = StatFields(pid);
  return f.empty() || f[0].empty() ? 0 : f[0][0];
}

std::string AroExecutable() {
  if (const char* env = std::getenv("ARO_EXE"); env && *env) return env;
  return ARO_EXE_PATH;
}

}  // namespace aro::testing
