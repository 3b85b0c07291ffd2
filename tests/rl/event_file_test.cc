// TensorBoard event files: CRC-32C against the standard test vectors, and a
// training's event files read back with our own framing reader and proto
// (every record's CRCs, the file version, decoded scalars equal to
// train.jsonl), across a resume that re-runs steps; and once more by Python
// (tests/rl/read_event_files.py) with python3-protobuf.
#include "core/rl/event_file.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <tuple>
#include <vector>

#include "core/common/fs.h"
#include "core/rl/tb_event.pb.h"
#include "core/rl/trainer.h"
#include "core/sim/env.h"
#include "core/sim/robot.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

uint32_t Crc(const std::string& s) { return Crc32c(s.data(), s.size()); }

// RFC 3720 (iSCSI) B.4 and the usual check value
TEST(Crc32cTest, StandardVectors) {
  EXPECT_EQ(Crc("123456789"), 0xE3069283u);
  EXPECT_EQ(Crc(std::string(32, '\0')), 0x8A9136AAu);
  EXPECT_EQ(Crc(std::string(32, '\xFF')), 0x62A8AB43u);
  std::string up, down;
  for (int i = 0; i < 32; ++i) up += static_cast<char>(i), down += static_cast<char>(31 - i);
  EXPECT_EQ(Crc(up), 0x46DD794Eu);
  EXPECT_EQ(Crc(down), 0x113FDB5Cu);
  EXPECT_EQ(Crc(""), 0u);
  // continuing a CRC over a second piece equals one pass over both
  EXPECT_EQ(Crc32c("6789", 4, Crc32c("12345", 5)), 0xE3069283u);
  // TFRecord's mask: rotate right 15, add a constant
  EXPECT_EQ(MaskCrc32c(0), 0xa282ead8u);
  EXPECT_EQ(MaskCrc32c(0x00008000u), 0xa282ead9u);
}

// (step, tag, value) of a scalar
using Point = std::tuple<int64_t, std::string, float>;

// the events of one file; fails the test on a bad length or data CRC or a
// torn record
std::vector<tb::Event> ReadEvents(const std::string& path) {
  auto text = ReadFile(path);
  EXPECT_TRUE(text.ok()) << text.error();
  const std::string& s = *text;
  std::vector<tb::Event> events;
  size_t at = 0;
  while (at < s.size()) {
    if (s.size() - at < 12) {
      ADD_FAILURE() << path << ": torn record header at " << at;
      break;
    }
    uint64_t length;
    uint32_t length_crc, data_crc;
    std::memcpy(&length, s.data() + at, 8);
    std::memcpy(&length_crc, s.data() + at + 8, 4);
    EXPECT_EQ(length_crc, MaskCrc32c(Crc32c(s.data() + at, 8))) << path << " at " << at;
    if (s.size() - at - 12 < length + 4) {
      ADD_FAILURE() << path << ": torn record at " << at;
      break;
    }
    const std::string data = s.substr(at + 12, length);
    std::memcpy(&data_crc, s.data() + at + 12 + length, 4);
    EXPECT_EQ(data_crc, MaskCrc32c(Crc(data))) << path << " at " << at;
    tb::Event event;
    EXPECT_TRUE(event.ParseFromString(data)) << path << " at " << at;
    events.push_back(event);
    at += 12 + length + 4;
  }
  return events;
}

std::vector<std::string> EventFiles(const std::string& dir) {
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.path().filename().string().rfind(kEventFilePrefix, 0) == 0)
      files.push_back(entry.path().string());
  std::sort(files.begin(), files.end());  // TensorBoard's order
  return files;
}

// the scalars TensorBoard shows for `dir`: files in name order, each opened
// by file_version, a SessionLog START dropping earlier points at steps >= its
// step (TensorBoard's purge of orphaned data)
std::vector<Point> ReadScalars(const std::string& dir, std::vector<int64_t>* restarts) {
  std::vector<Point> points;
  for (const std::string& file : EventFiles(dir)) {
    auto events = ReadEvents(file);
    EXPECT_FALSE(events.empty()) << file;
    if (events.empty()) continue;
    EXPECT_EQ(events[0].file_version(), "brain.Event:2") << file;
    EXPECT_GT(events[0].wall_time(), 1.6e9) << "seconds since the epoch";
    const std::string named =
        kEventFilePrefix + std::to_string(static_cast<int64_t>(events[0].wall_time())) + ".";
    EXPECT_EQ(fs::path(file).filename().string().rfind(named, 0), 0u)
        << file << " is named after its creation time and host";
    for (size_t i = 1; i < events.size(); ++i) {
      const tb::Event& e = events[i];
      if (e.has_session_log()) {
        EXPECT_EQ(e.session_log().status(), tb::SessionLog::START);
        restarts->push_back(e.step());
        points.erase(std::remove_if(points.begin(), points.end(),
                                    [&](const Point& p) { return std::get<0>(p) >= e.step(); }),
                     points.end());
        continue;
      }
      EXPECT_TRUE(e.has_summary()) << file << " event " << i;
      for (const auto& v : e.summary().value()) {
        EXPECT_TRUE(v.has_simple_value()) << v.tag();
        points.emplace_back(e.step(), v.tag(), v.simple_value());
      }
    }
  }
  return points;
}

// what train.jsonl says TensorBoard should show, and the records themselves
std::vector<Point> ExpectedScalars(const std::string& dir, std::vector<TrainingRecord>* records) {
  std::vector<Point> points;
  std::ifstream in(dir + "/" + kRecordsFile);
  std::string line;
  while (std::getline(in, line)) {
    auto record = RecordFromJson(nlohmann::json::parse(line));
    EXPECT_TRUE(record.ok()) << record.error();
    records->push_back(*record);
    for (const auto& [tag, value] : RecordScalars(*record))
      points.emplace_back(RecordStep(*record), tag, static_cast<float>(value));
  }
  return points;
}

// sorted by step then tag: JSON sorts the terms by name, the trainer does not
std::vector<Point> Sorted(std::vector<Point> points) {
  std::sort(points.begin(), points.end());
  return points;
}

// the value of `tag` at `step`, NaN when absent
float At(const std::vector<Point>& points, int64_t step, const std::string& tag) {
  for (const auto& [s, t, v] : points)
    if (s == step && t == tag) return v;
  return std::nanf("");
}

float Term(const NamedValues& terms, const std::string& name) {
  for (const auto& [n, v] : terms)
    if (n == name) return static_cast<float>(v);
  return std::nanf("");
}

void ReachReward(const StepView& s, RewardTerms& r) {
  r.add("dist", -std::fabs(s.qpos(0) - 0.5));
  r.add("ctrl", -0.01 * s.action_squared_norm());
}

class EventFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("aro_rl_events");
    std::ofstream(dir_ + "/point_mass.xml") << testing::kPointMassXml;
  }
  void TearDown() override { fs::remove_all(dir_); }

  // a point-mass training of `steps` in out/, resumed when asked
  void Train(int64_t steps, bool resume) {
    auto spec = GenericRobot(dir_ + "/point_mass.xml");
    ASSERT_TRUE(spec.ok()) << spec.error();
    spec->frame_skip = 5;
    spec->max_episode_steps = 50;
    auto env = Env::Create(*spec);
    ASSERT_TRUE(env.ok()) << env.error();
    SacConfig c;
    c.batch_size = 32;
    c.hidden_size = 16;
    c.learning_starts = 200;
    c.total_steps = steps;
    c.eval_interval = 300;
    c.eval_episodes = 2;
    c.log_interval = 100;
    c.checkpoint_interval = 300;
    c.seed = 5;
    TrainOptions o;
    o.reward = ReachReward;
    o.out_dir = out();
    o.resume = resume;
    auto r = aro::Train(c, **env, o);
    ASSERT_TRUE(r.ok()) << r.error();
  }
  std::string out() const { return dir_ + "/out"; }

  std::string dir_;
};

TEST_F(EventFileTest, ScalarsEqualTrainJsonl) {
  Train(700, /*resume=*/false);
  ASSERT_EQ(EventFiles(out()).size(), 1u);
  std::vector<int64_t> restarts;
  std::vector<TrainingRecord> records;
  const std::vector<Point> read = ReadScalars(out(), &restarts);
  EXPECT_TRUE(restarts.empty());
  EXPECT_EQ(Sorted(read), Sorted(ExpectedScalars(out(), &records)));

  // each kind of scalar is there, by name, with the record's value
  int episodes = 0, logs = 0, evals = 0;
  for (const TrainingRecord& r : records) {
    if (const auto* e = std::get_if<EpisodeRecord>(&r)) {
      ++episodes;
      EXPECT_EQ(At(read, e->step, "rollout/return"), static_cast<float>(e->ret));
      EXPECT_EQ(At(read, e->step, "rollout/length"), static_cast<float>(e->length));
      EXPECT_EQ(At(read, e->step, "reward/dist"), Term(e->terms, "dist"));
      EXPECT_EQ(At(read, e->step, "reward/ctrl"), Term(e->terms, "ctrl"));
    } else if (const auto* l = std::get_if<LogRecord>(&r)) {
      ++logs;
      EXPECT_EQ(At(read, l->step, "train/critic_loss"), static_cast<float>(l->critic_loss));
      EXPECT_EQ(At(read, l->step, "train/actor_loss"), static_cast<float>(l->actor_loss));
      EXPECT_EQ(At(read, l->step, "train/ent_coef"), static_cast<float>(l->ent_coef));
      EXPECT_EQ(At(read, l->step, "train/entropy"), static_cast<float>(l->entropy));
      EXPECT_EQ(At(read, l->step, "time/env_steps_per_s"), static_cast<float>(l->env_steps_per_s));
    } else if (const auto* v = std::get_if<EvalRecord>(&r)) {
      ++evals;
      EXPECT_EQ(At(read, v->step, "eval/mean_return"), static_cast<float>(v->mean_return));
      EXPECT_EQ(At(read, v->step, "eval_reward/dist"), Term(v->terms, "dist"));
      EXPECT_TRUE(std::isnan(At(read, v->step, "eval/task_score"))) << "no evaluation function ran";
    }
  }
  EXPECT_EQ(episodes, 14);  // 700 steps of 50
  EXPECT_GE(logs, 7);
  EXPECT_EQ(evals, 3);  // at 300, 600 and the last step
  EXPECT_GT(At(read, 700, "train/critic_loss"), 0.f);

  // a fresh training in the same folder starts a clean curve
  Train(300, /*resume=*/false);
  EXPECT_EQ(EventFiles(out()).size(), 1u);
  records.clear();
  EXPECT_EQ(Sorted(ReadScalars(out(), &restarts)), Sorted(ExpectedScalars(out(), &records)));
}

// a resumed training appends a new file that starts just after the
// checkpoint; the points the killed process logged after it are dropped
TEST_F(EventFileTest, ResumeAppendsAFileAndDropsReRunSteps) {
  Train(600, /*resume=*/false);  // ends with a checkpoint at 600
  const std::string saved = dir_ + "/agent_600.ckpt";
  fs::copy_file(out() + "/" + kAgentFile, saved);
  Train(900, /*resume=*/true);  // logs 601..900, then "killed":
  fs::copy_file(saved, out() + "/" + kAgentFile, fs::copy_options::overwrite_existing);
  Train(900, /*resume=*/true);  // runs 601..900 again from the checkpoint

  ASSERT_EQ(EventFiles(out()).size(), 3u);
  std::vector<int64_t> restarts;
  std::vector<TrainingRecord> records;
  const std::vector<Point> read = ReadScalars(out(), &restarts);
  EXPECT_EQ(restarts, (std::vector<int64_t>{601, 601}));
  const std::vector<Point> expected = ExpectedScalars(out(), &records);
  EXPECT_EQ(Sorted(read), Sorted(expected));
  EXPECT_EQ(RecordStep(records.back()), 900);
}

// Debian's interpreter, where python3-protobuf installs
std::string Python() { return fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3"; }

// an independent reader (Python: its own framing and CRC-32C, the protobuf
// runtime) sees the same curves, restarts included
TEST_F(EventFileTest, PythonProtobufReadsTheSameScalars) {
  if (std::system((Python() + " -c 'import google.protobuf' >/dev/null 2>&1").c_str()) != 0)
    GTEST_SKIP() << "python3-protobuf is missing (scripts/packages.txt lists it)";
  Train(600, /*resume=*/false);
  Train(900, /*resume=*/true);
  const std::string script = std::string(ARO_SOURCE_DIR) + "/tests/rl/read_event_files.py";
  const std::string cmd = Python() + " " + script + " " + ARO_TB_PROTO_PY_DIR + " " + out() + " " +
                          dir_ + "/python.json >" + dir_ + "/python.log 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << ReadFile(dir_ + "/python.log").value();
  auto py = ReadJson(dir_ + "/python.json");
  ASSERT_TRUE(py.ok()) << py.error();
  EXPECT_EQ((*py)["versions"], nlohmann::json({"brain.Event:2", "brain.Event:2"}));
  EXPECT_EQ((*py)["restarts"], nlohmann::json({601}));
  std::vector<Point> read;
  for (const auto& p : (*py)["points"])
    read.emplace_back(p[0].get<int64_t>(), p[1].get<std::string>(),
                      static_cast<float>(p[2].get<double>()));
  std::vector<TrainingRecord> records;
  const std::vector<Point> expected = ExpectedScalars(out(), &records);
  EXPECT_GT(expected.size(), 100u);
  EXPECT_EQ(Sorted(read), Sorted(expected));
}

TEST(EventFileWriterTest, TaskScoreOfAnEvaluationIsAScalar) {
  EvalRecord v;
  v.step = 5;
  v.mean_return = 2;
  v.task_score = 0.75;
  v.terms = {{"forward", 1.5}};
  v.std_return = std::nan("");  // left out
  NamedValues scalars = RecordScalars(TrainingRecord(v));
  EXPECT_EQ(scalars, (NamedValues{{"eval/mean_return", 2},
                                  {"eval/mean_length", 0},
                                  {"eval/task_score", 0.75},
                                  {"eval_reward/forward", 1.5}}));
  // and it survives train.jsonl
  auto back = RecordFromJson(RecordToJson(TrainingRecord(v)));
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_EQ(std::get<EvalRecord>(*back).task_score, 0.75);
  EXPECT_TRUE(
      std::isnan(std::get<EvalRecord>(*RecordFromJson(RecordToJson(EvalRecord()))).task_score));

  // two writers in one second get two files
  std::string dir = testing::MakeTempDir("aro_rl_writer");
  auto a = EventFileWriter::Create(dir);
  auto b = EventFileWriter::Create(dir);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_NE((*a)->path(), (*b)->path());
  ASSERT_TRUE((*a)->Write(TrainingRecord(v)).ok());
  auto events = ReadEvents((*a)->path());
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[1].step(), 5);
  EXPECT_EQ(events[1].summary().value(2).tag(), "eval/task_score");
  EXPECT_EQ(events[1].summary().value(2).simple_value(), 0.75f);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace aro
