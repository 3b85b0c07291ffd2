#include "core/llm/transcript.h"

#include <chrono>
#include <ctime>
#include <sstream>

#include <fmt/format.h>

#include "core/common/fs.h"
#include "core/common/log.h"

namespace aro {
namespace {

using nlohmann::json;

std::string NowUtc() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string Fnv1a(const std::string& bytes) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return fmt::format("{:016x}", h);
}

// first difference between recorded and requested messages, or ""
std::string Difference(const json& recorded, const json& now) {
  if (recorded.size() != now.size())
    return fmt::format("{} messages recorded, {} now", recorded.size(), now.size());
  for (size_t i = 0; i < now.size(); ++i) {
    if (recorded[i].value("role", "") != now[i].value("role", ""))
      return fmt::format("message {} has another role", i);
    std::string a = recorded[i].value("content", ""), b = now[i].value("content", "");
    if (a != b) {
      size_t k = 0;
      while (k < a.size() && k < b.size() && a[k] == b[k]) ++k;
      return fmt::format("message {} ({}) differs from character {}", i,
                         now[i].value("role", ""), k);
    }
    if (recorded[i].value("images", json::array()) != now[i].value("images", json::array()))
      return fmt::format("message {} has other images", i);
  }
  return "";
}

}  // namespace

std::string DescribeTag(const RequestTag& tag) {
  return fmt::format("{} iteration {} candidate {} attempt {} turn {}", LlmModuleName(tag.module),
                     tag.iteration, tag.candidate, tag.attempt, tag.turn);
}

json MessagesToJson(const std::vector<ChatMessage>& messages) {
  json out = json::array();
  for (const ChatMessage& m : messages) {
    json j = {{"role", m.role}, {"content", m.text}};
    if (!m.png_images.empty()) {
      json images = json::array();
      for (const std::string& png : m.png_images)
        images.push_back({{"bytes", png.size()}, {"fnv1a", Fnv1a(png)}});
      j["images"] = images;
    }
    out.push_back(j);
  }
  return out;
}

json EntryToJson(const TranscriptEntry& e) {
  json j = {{"time", e.time},
            {"module", LlmModuleName(e.tag.module)},
            {"iteration", e.tag.iteration},
            {"candidate", e.tag.candidate},
            {"attempt", e.tag.attempt},
            {"turn", e.tag.turn},
            {"provider", e.provider},
            {"model", e.model},
            {"messages", e.messages},
            {"reply", e.reply},
            {"usage",
             {{"prompt_tokens", e.prompt_tokens},
              {"completion_tokens", e.completion_tokens},
              {"cost_usd", e.cost_usd}}},
            {"latency_s", e.latency_s}};
  if (!e.error.empty()) j["error"] = e.error;
  if (e.choice != 0) j["choice"] = e.choice;
  return j;
}

Result<TranscriptEntry> EntryFromJson(const json& j) {
  if (!j.is_object() || !j.contains("module") || !j.contains("reply"))
    return MakeError("not a transcript entry (needs \"module\" and \"reply\")");
  try {
    TranscriptEntry e;
    e.time = j.value("time", "");
    const std::string module = j.at("module").get<std::string>();
    auto parsed = ParseLlmModule(module);
    if (!parsed) return MakeError("bad transcript entry: unknown module \"" + module + "\"");
    e.tag.module = *parsed;
    e.tag.iteration = j.value("iteration", 0);
    e.tag.candidate = j.value("candidate", 0);
    e.tag.attempt = j.value("attempt", 0);
    e.tag.turn = j.value("turn", 0);
    e.provider = j.value("provider", "");
    e.model = j.value("model", "");
    e.messages = j.value("messages", json::array());
    e.reply = j.at("reply").get<std::string>();
    if (j.contains("usage") && j["usage"].is_object()) {
      e.prompt_tokens = j["usage"].value("prompt_tokens", 0);
      e.completion_tokens = j["usage"].value("completion_tokens", 0);
      e.cost_usd = j["usage"].value("cost_usd", 0.0);
    }
    e.latency_s = j.value("latency_s", 0.0);
    e.error = j.value("error", "");
    e.choice = j.value("choice", 0);
    return e;
  } catch (const json::exception& ex) {
    return MakeError(std::string("bad transcript entry: ") + ex.what());
  }
}

Status TranscriptWriter::Append(const TranscriptEntry& entry) {
  std::lock_guard<std::mutex> lock(mutex_);
  // invalid UTF-8 from a server must not make dump() throw
  return AppendLine(path_, EntryToJson(entry).dump(-1, ' ', false,
                                                   json::error_handler_t::replace));
}

Result<std::vector<TranscriptEntry>> ReadTranscript(const std::string& path) {
  auto text = ReadFile(path);
  if (!text.ok()) return MakeError("cannot read transcript: " + text.error());
  std::vector<TranscriptEntry> entries;
  std::istringstream in(text.value());
  std::string line;
  int number = 0;
  bool last_line_complete = !text.value().empty() && text.value().back() == '\n';
  std::vector<std::string> lines;
  while (std::getline(in, line)) lines.push_back(line);
  for (const std::string& l : lines) {
    ++number;
    if (l.find_first_not_of(" \t\r") == std::string::npos) continue;
    json j = json::parse(l, nullptr, false);
    if (j.is_discarded()) {
      if (number == static_cast<int>(lines.size()) && !last_line_complete) {
        spdlog::warn("transcript {}: skipping a torn last line", path);
        continue;
      }
      return MakeError(fmt::format("transcript {} line {}: not JSON", path, number));
    }
    auto entry = EntryFromJson(j);
    if (!entry.ok())
      return MakeError(fmt::format("transcript {} line {}: {}", path, number, entry.error()));
    entries.push_back(std::move(entry.value()));
  }
  return entries;
}

Result<std::unique_ptr<ReplayProvider>> ReplayProvider::Open(const std::string& path) {
  if (path.empty())
    return MakeError("the replay provider needs a transcript: --transcript RUN/transcript.jsonl");
  auto entries = ReadTranscript(path);
  if (!entries.ok()) return MakeError(entries.error());
  std::unique_ptr<ReplayProvider> p(new ReplayProvider());
  p->path_ = path;
  for (TranscriptEntry& e : entries.value()) {
    if (!e.error.empty()) continue;
    if (!e.model.empty()) p->model_ = e.model;
    Key key{e.tag.module, e.tag.iteration, e.tag.candidate, e.tag.attempt, e.tag.turn};
    p->entries_[key] = std::move(e);
  }
  if (p->entries_.empty())
    return MakeError(fmt::format("transcript {} holds no successful exchanges", path));
  return p;
}

Result<ChatReply> ReplayProvider::Chat(const std::vector<ChatMessage>& messages,
                                       const ChatOptions& options) {
  const RequestTag& t = options.tag;
  Key key{t.module, t.iteration, t.candidate, t.attempt, t.turn};
  auto it = entries_.find(key);
  if (it == entries_.end())
    return MakeError(fmt::format(
        "replay: transcript {} has no reply for {} ({} exchanges recorded); the "
        "run being replayed went further or differently than the recorded one",
        path_, DescribeTag(t), entries_.size()));
  const TranscriptEntry& e = it->second;
  std::string diff = Difference(e.messages, MessagesToJson(messages));
  if (!diff.empty()) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++mismatches_;
    spdlog::warn("replay: the prompt for {} differs from the recorded one ({}); "
                 "serving the recorded reply", DescribeTag(t), diff);
  }
  if (options.on_delta) options.on_delta(e.reply);
  ChatReply reply;
  reply.text = e.reply;
  reply.prompt_tokens = e.prompt_tokens;
  reply.completion_tokens = e.completion_tokens;
  reply.latency_s = e.latency_s;
  reply.model = e.model;
  reply.choice = e.choice;
  return reply;
}

Result<ChatReply> RecordingProvider::Chat(const std::vector<ChatMessage>& messages,
                                          const ChatOptions& options) {
  auto reply = inner_->Chat(messages, options);
  Record(messages, options.tag, reply);
  return reply;
}

std::vector<Result<ChatReply>> RecordingProvider::ChatChoices(
    const std::vector<ChatMessage>& messages, const ChatOptions& options, int n) {
  auto replies = inner_->ChatChoices(messages, options, n);
  for (size_t i = 0; i < replies.size(); ++i)
    Record(messages, ChoiceTag(options.tag, static_cast<int>(i)), replies[i]);
  return replies;
}

void RecordingProvider::Record(const std::vector<ChatMessage>& messages, const RequestTag& tag,
                               const Result<ChatReply>& reply) {
  if (reply.ok() && meter_ != nullptr) meter_->Add(LlmModuleName(tag.module), reply.value());
  if (transcript_ == nullptr) return;
  TranscriptEntry e;
  e.time = NowUtc();
  e.tag = tag;
  e.provider = inner_->name();
  e.messages = MessagesToJson(messages);
  if (reply.ok()) {
    e.model = reply->model;
    e.reply = reply->text;
    e.prompt_tokens = reply->prompt_tokens;
    e.completion_tokens = reply->completion_tokens;
    e.latency_s = reply->latency_s;
    e.choice = reply->choice;
    if (meter_ != nullptr) e.cost_usd = meter_->Cost(reply.value());
  } else {
    e.model = inner_->model();
    e.error = reply.error();
  }
  Status s = transcript_->Append(e);
  if (s.ok()) return;
  if (on_failure_)
    on_failure_(s);
  else
    spdlog::warn("cannot append to transcript {}: {}", transcript_->path(), s.error());
}

}  // namespace aro
