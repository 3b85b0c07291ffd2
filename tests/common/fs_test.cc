#include "core/common/fs.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/test_support.h"

namespace aro {
namespace {

std::vector<std::string> FilesIn(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    names.push_back(e.path().filename().string());
  return names;
}

// the descriptor of this process that has `path` open, or -1
int OpenDescriptorOf(const std::string& path) {
  for (const auto& e : std::filesystem::directory_iterator("/proc/self/fd")) {
    std::error_code ec;
    auto target = std::filesystem::read_symlink(e.path(), ec);
    if (!ec && target == std::filesystem::path(path)) return std::stoi(e.path().filename());
  }
  return -1;
}

TEST(WriteAtomic, ReplacesTheFileAndLeavesNoTemporary) {
  std::string dir = testing::MakeTempDir("aro_fs");
  std::string path = dir + "/sub/run.json";  // the folder is created
  ASSERT_TRUE(WriteFileAtomic(path, "first").ok());
  ASSERT_TRUE(WriteFileAtomic(path, "second").ok());
  EXPECT_EQ(ReadFile(path).value(), "second");
  EXPECT_EQ(FilesIn(dir + "/sub"), std::vector<std::string>{"run.json"});
}

TEST(WriteAtomic, AFailedStreamKeepsTheOldFile) {
  std::string dir = testing::MakeTempDir("aro_fs");
  std::string path = dir + "/agent.ckpt";
  ASSERT_TRUE(WriteFileAtomic(path, "old").ok());
  Status s = WriteStreamAtomic(path, [](std::ostream& out) {
    out << "half of a checkpoint";
    out.setstate(std::ios::badbit);  // what a failed write leaves
  });
  EXPECT_FALSE(s.ok());
  // the file people know, not the temporary one that is gone again
  EXPECT_EQ(s.error().rfind("cannot write " + path + ": ", 0), 0u) << s.error();
  EXPECT_EQ(ReadFile(path).value(), "old");
  EXPECT_EQ(FilesIn(dir), std::vector<std::string>{"agent.ckpt"});
}

TEST(WriteAtomic, AThrowingWriterIsAnErrorAndLeavesNoTemporary) {
  std::string dir = testing::MakeTempDir("aro_fs");
  Status s = WriteStreamAtomic(dir + "/policy.pt", [](std::ostream& out) {
    out << "part";
    throw std::runtime_error("serializer broke");
  });
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().find("serializer broke"), std::string::npos) << s.error();
  EXPECT_TRUE(FilesIn(dir).empty());
}

TEST(WriteAtomic, UnwritableFolderIsAnErrorNamingThePath) {
  Status s = WriteFileAtomic("/proc/aro-no-such-dir/x.json", "{}");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().find("/proc/aro-no-such-dir/x.json"), std::string::npos) << s.error();
}

// a worker or compiler forked while a checkpoint streams must not inherit
// the temporary file, and no descriptor stays open afterwards
TEST(WriteAtomic, TemporaryIsCloseOnExecAndClosed) {
  std::string dir = testing::MakeTempDir("aro_fs");
  std::string path = dir + "/policy.pt";
  int flags = -1;
  std::string tmp;
  ASSERT_TRUE(WriteStreamAtomic(path, [&](std::ostream& out) {
                out << "weights";
                out.flush();
                for (const std::string& name : FilesIn(dir))
                  if (name.rfind("policy.pt.tmp.", 0) == 0) tmp = dir + "/" + name;
                int fd = OpenDescriptorOf(tmp);
                if (fd >= 0) flags = ::fcntl(fd, F_GETFD);
              }).ok());
  ASSERT_FALSE(tmp.empty());
  ASSERT_GE(flags, 0) << "no descriptor open on " << tmp;
  EXPECT_TRUE(flags & FD_CLOEXEC);
  EXPECT_EQ(OpenDescriptorOf(tmp), -1);
  EXPECT_EQ(OpenDescriptorOf(path), -1);
  EXPECT_EQ(ReadFile(path).value(), "weights");
}

// threads writing the same file (status updates from two jobs) each leave a
// whole content, never a mix, and no temporary files
TEST(WriteAtomic, ConcurrentWritersOfOnePathNeverTearIt) {
  std::string dir = testing::MakeTempDir("aro_fs");
  std::string path = dir + "/status.json";
  const std::string a(100000, 'a'), b(100000, 'b');
  std::vector<std::thread> writers;
  for (const std::string* content : {&a, &b})
    writers.emplace_back([&, content] {
      for (int i = 0; i < 50; ++i) EXPECT_TRUE(WriteFileAtomic(path, *content).ok());
    });
  for (auto& t : writers) t.join();
  std::string last = ReadFile(path).value();
  EXPECT_TRUE(last == a || last == b);
  EXPECT_EQ(FilesIn(dir), std::vector<std::string>{"status.json"});
}

// what `aro resume` does first: a killed worker's half checkpoint goes, a
// live process's temporary and ordinary files stay
TEST(RemoveStaleTemporaries, RemovesOnlyThoseOfDeadProcesses) {
  std::string dir = testing::MakeTempDir("aro_fs");
  pid_t child = fork();
  if (child == 0) _exit(0);
  ASSERT_GT(child, 0);
  ASSERT_EQ(waitpid(child, nullptr, 0), child);  // reaped: no such process now
  const std::string dead = std::to_string(child), live = std::to_string(getpid());
  ASSERT_TRUE(
      WriteFileAtomic(dir + "/iter_00/cand_00/train/agent.ckpt.tmp." + dead + ".7", "x").ok());
  ASSERT_TRUE(WriteFileAtomic(dir + "/run.json.tmp." + dead, "x").ok());  // without the counter
  ASSERT_TRUE(WriteFileAtomic(dir + "/status.json.tmp." + live + ".2", "x").ok());
  ASSERT_TRUE(WriteFileAtomic(dir + "/notes.tmp.txt", "x").ok());
  ASSERT_TRUE(WriteFileAtomic(dir + "/run.json", "{}").ok());
  EXPECT_EQ(RemoveStaleTemporaries(dir), 2);
  EXPECT_TRUE(FilesIn(dir + "/iter_00/cand_00/train").empty());
  std::vector<std::string> left = FilesIn(dir);
  std::sort(left.begin(), left.end());
  EXPECT_EQ(left, (std::vector<std::string>{"iter_00", "notes.tmp.txt", "run.json",
                                            "status.json.tmp." + live + ".2"}));
  EXPECT_EQ(RemoveStaleTemporaries(dir + "/no-such-folder"), 0);
}

TEST(AppendLine, AddsWholeLines) {
  std::string path = testing::MakeTempDir("aro_fs") + "/train.jsonl";
  ASSERT_TRUE(AppendLine(path, "{\"step\":1}").ok());
  ASSERT_TRUE(AppendLine(path, "{\"step\":2}").ok());
  EXPECT_EQ(ReadFile(path).value(), "{\"step\":1}\n{\"step\":2}\n");
}

// A line that does not fit (here past a file-size limit, as on a full disk)
// is an error naming the file and the OS's reason, and leaves no torn line:
// the file ends with the last whole line, and an append after the limit is
// lifted starts a line of its own. Atomic writes fail the same way, naming
// the target.
TEST(AppendLine, AFailedAppendNamesTheFileAndLeavesNoTornLine) {
  const std::string dir = testing::MakeTempDir("aro_fs");
  const std::string path = dir + "/events.jsonl";
  ASSERT_TRUE(AppendLine(path, "{\"line\":1}").ok());
  pid_t pid = fork();
  if (pid == 0) {
    signal(SIGXFSZ, SIG_IGN);
    struct rlimit limit {};
    getrlimit(RLIMIT_FSIZE, &limit);
    limit.rlim_cur = 20;  // the first line is 11 bytes: the second fits in part
    setrlimit(RLIMIT_FSIZE, &limit);
    Status torn = AppendLine(path, "{\"line\":2222}");
    Status atomic = WriteFileAtomic(dir + "/metrics.json", std::string(100, 'x'));
    bool named = !torn.ok() && torn.error() == "cannot append to " + path + ": File too large" &&
                 !atomic.ok() &&
                 atomic.error() == "cannot write " + dir + "/metrics.json: File too large";
    _exit(named ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "the errors did not name the files";
  EXPECT_EQ(ReadFile(path).value(), "{\"line\":1}\n");
  EXPECT_EQ(FilesIn(dir), std::vector<std::string>{"events.jsonl"});
  ASSERT_TRUE(AppendLine(path, "{\"line\":3}").ok());
  EXPECT_EQ(ReadFile(path).value(), "{\"line\":1}\n{\"line\":3}\n");
}

}  // namespace
}  // namespace aro
