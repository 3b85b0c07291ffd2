#include "core/rl/event_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>

#include "core/rl/tb_event.pb.h"

namespace aro {
namespace {

constexpr uint32_t kCastagnoli = 0x82F63B78u;  // reflected

const std::array<uint32_t, 256>& CrcTable() {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ kCastagnoli : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  return table;
}

double WallTime() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string HostName() {
  char host[256] = {};
  if (gethostname(host, sizeof(host) - 1) != 0 || host[0] == '\0') return "localhost";
  return host;
}

void Add(NamedValues* out, const std::string& tag, double value) {
  if (std::isfinite(value)) out->emplace_back(tag, value);
}

void AddTerms(NamedValues* out, const std::string& prefix, const NamedValues& terms) {
  for (const auto& [name, value] : terms) Add(out, prefix + name, value);
}

}  // namespace

uint32_t Crc32c(const void* data, size_t size, uint32_t crc) {
  const auto& table = CrcTable();
  const auto* p = static_cast<const unsigned char*>(data);
  crc = ~crc;
  for (size_t i = 0; i < size; ++i) crc = table[(crc ^ p[i]) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}

uint32_t MaskCrc32c(uint32_t crc) { return ((crc >> 15) | (crc << 17)) + 0xa282ead8u; }

std::string FrameRecord(const std::string& data) {
  // little-endian on every platform we build for (x86-64, aarch64)
  const uint64_t length = data.size();
  char header[12];
  std::memcpy(header, &length, 8);
  const uint32_t length_crc = MaskCrc32c(Crc32c(header, 8));
  std::memcpy(header + 8, &length_crc, 4);
  const uint32_t data_crc = MaskCrc32c(Crc32c(data.data(), data.size()));
  std::string out(header, 12);
  out += data;
  out.append(reinterpret_cast<const char*>(&data_crc), 4);
  return out;
}

NamedValues RecordScalars(const TrainingRecord& record) {
  NamedValues out;
  if (const auto* e = std::get_if<EpisodeRecord>(&record)) {
    Add(&out, "rollout/return", e->ret);
    Add(&out, "rollout/length", e->length);
    AddTerms(&out, "reward/", e->terms);
  } else if (const auto* l = std::get_if<LogRecord>(&record)) {
    Add(&out, "train/critic_loss", l->critic_loss);
    Add(&out, "train/actor_loss", l->actor_loss);
    Add(&out, "train/ent_coef", l->ent_coef);
    Add(&out, "train/ent_coef_loss", l->ent_coef_loss);
    Add(&out, "train/entropy", l->entropy);
    Add(&out, "rollout/recent_return", l->recent_return);
    Add(&out, "time/env_steps_per_s", l->env_steps_per_s);
    Add(&out, "time/updates_per_s", l->updates_per_s);
    Add(&out, "time/update_ms", l->update_ms);
  } else if (const auto* v = std::get_if<EvalRecord>(&record)) {
    Add(&out, "eval/mean_return", v->mean_return);
    Add(&out, "eval/std_return", v->std_return);
    Add(&out, "eval/mean_length", v->mean_length);
    Add(&out, "eval/task_score", v->task_score);
    AddTerms(&out, "eval_reward/", v->terms);
  }
  return out;
}

Result<std::unique_ptr<EventFileWriter>> EventFileWriter::Create(const std::string& dir) {
  const double now = WallTime();
  const std::string base =
      dir + "/" + kEventFilePrefix + std::to_string(static_cast<int64_t>(now)) + "." + HostName();
  std::string path = base;
  int fd = -1;
  for (int n = 1; n < 1000; ++n) {
    fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_APPEND | O_CLOEXEC, 0644);
    if (fd >= 0 || errno != EEXIST) break;
    path = base + "." + std::to_string(n);
  }
  if (fd < 0) return MakeError("cannot create " + path + ": " + std::strerror(errno));
  std::unique_ptr<EventFileWriter> writer(new EventFileWriter(fd, path));
  tb::Event event;
  event.set_wall_time(now);
  event.set_file_version("brain.Event:2");
  if (Status s = writer->Append(event.SerializeAsString()); !s) return Error{s.error()};
  return {std::move(writer)};
}

EventFileWriter::~EventFileWriter() { ::close(fd_); }

Status EventFileWriter::WriteScalars(int64_t step, const NamedValues& values) {
  tb::Event event;
  event.set_wall_time(WallTime());
  event.set_step(step);
  tb::Summary* summary = event.mutable_summary();
  for (const auto& [tag, value] : values) {
    tb::Summary::Value* v = summary->add_value();
    v->set_tag(tag);
    v->set_simple_value(static_cast<float>(value));
  }
  return Append(event.SerializeAsString());
}

Status EventFileWriter::WriteRestart(int64_t step) {
  tb::Event event;
  event.set_wall_time(WallTime());
  event.set_step(step);
  event.mutable_session_log()->set_status(tb::SessionLog::START);
  return Append(event.SerializeAsString());
}

// one write per record (O_APPEND): a killed process leaves at most a torn
// last record, which readers stop at
Status EventFileWriter::Append(const std::string& event) {
  const std::string record = FrameRecord(event);
  size_t done = 0;
  while (done < record.size()) {
    ssize_t n = ::write(fd_, record.data() + done, record.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return MakeError("cannot write " + path_ + ": " + std::strerror(errno));
    done += static_cast<size_t>(n);
  }
  return Status::Ok();
}

}  // namespace aro
