#include "core/rl/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>

#include <fmt/format.h>
#include <sstream>

#include "core/common/binary_io.h"
#include "core/common/fs.h"
#include "core/rl/event_file.h"
#include "core/rl/policy.h"
#include "core/rl/replay_buffer.h"
#include "core/rl/sac_agent.h"
#include "core/sim/rollout.h"

namespace aro {
namespace {

using Clock = std::chrono::steady_clock;
constexpr char kCheckpointMagic[4] = {'A', 'C', 'K', '1'};

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// evaluation episodes draw from their own stream (base seed ^ 0xE7A1), the
// round in the high bits of the index: they never repeat a training reset
uint64_t EvalSeed(uint64_t seed, int64_t round, int k) {
  return EpisodeSeed(seed ^ 0xE7A1ull, (static_cast<uint64_t>(round) << 20) ^ k);
}

std::string RobotId(const RobotSpec& spec) { return spec.generic ? spec.mjcf_path : spec.name; }

struct StatSums {
  double critic = 0, actor = 0, alpha = 0, alpha_loss = 0, entropy = 0, update_s = 0;
  int64_t n = 0;
  void Add(const SacUpdateStats& s, double secs) {
    critic += s.critic_loss, actor += s.actor_loss, alpha += s.ent_coef;
    alpha_loss += s.ent_coef_loss, entropy += s.entropy, update_s += secs, ++n;
  }
};

// the trainer's own state that a checkpoint carries besides agent and buffer
struct LoopState {
  int64_t step = 0;
  int64_t episodes = 0;
  int64_t eval_rounds = 0;
  int successful_evals = 0;   // all-success evaluations in a row (the stop rule)
  int64_t learning_starts = -1;  // the run's own (0 after a warm start); -1: the config's
  double learning_rate = 0;      // Adam's (warm_learning_rate after a warm start); 0: the config's
  std::deque<double> recent;  // last 10 episode returns
  double wall_offset = 0;     // wall time of the run before this process
};

void SaveCheckpoint(const LoopState& st, const std::mt19937_64& rng, const SacAgent& agent,
                    const ReplayBuffer& buffer, std::ostream& out) {
  std::ostringstream rs;
  rs << rng;
  nlohmann::json h = {{"step", st.step},
                      {"episodes", st.episodes},
                      {"eval_rounds", st.eval_rounds},
                      {"successful_evals", st.successful_evals},
                      {"learning_starts", st.learning_starts},
                      {"learning_rate", st.learning_rate},
                      {"recent", std::vector<double>(st.recent.begin(), st.recent.end())},
                      {"wall_s", st.wall_offset},
                      {"rng", rs.str()}};
  std::string header = h.dump();
  PutArray(out, kCheckpointMagic, 4);
  Put(out, static_cast<uint32_t>(header.size()));
  out << header;
  agent.Save(out);
  buffer.Save(out);
}

Status ParseCheckpointHeader(const std::string& path, const std::string& header, LoopState* st,
                             std::mt19937_64* rng) {
  auto h = nlohmann::json::parse(header, nullptr, /*allow_exceptions=*/false);
  if (h.is_discarded()) return MakeError(path + " has a malformed header");
  try {
    st->step = h.at("step").get<int64_t>();
    st->episodes = h.at("episodes").get<int64_t>();
    st->eval_rounds = h.at("eval_rounds").get<int64_t>();
    st->successful_evals = h.value("successful_evals", 0);  // older checkpoints: none
    st->learning_starts = h.value("learning_starts", int64_t{-1});
    st->learning_rate = h.value("learning_rate", 0.0);
    auto recent = h.at("recent").get<std::vector<double>>();
    st->recent.assign(recent.begin(), recent.end());
    st->wall_offset = h.at("wall_s").get<double>();
    std::istringstream rs(h.at("rng").get<std::string>());
    rs >> *rng;
    if (!rs) return MakeError(path + " has a bad generator state");
  } catch (const nlohmann::json::exception& e) {
    return MakeError(path + " has a bad header: " + e.what());
  }
  return Status::Ok();
}

// the magic and the header, leaving `in` at the agent's state
Status ReadCheckpointHeader(const std::string& path, std::istream& in, LoopState* st,
                            std::mt19937_64* rng) {
  char magic[4];
  uint32_t len = 0;
  if (!GetArray(in, magic, 4) || std::memcmp(magic, kCheckpointMagic, 4) != 0 || !Get(in, &len) ||
      len > (1u << 24))
    return MakeError(path + " is not an aro agent checkpoint");
  std::string header(len, '\0');
  if (!GetArray(in, header.data(), len)) return MakeError(path + " is truncated");
  return ParseCheckpointHeader(path, header, st, rng);
}

// The buffer's states must fit `env`'s replay state; legacy ones are
// upgraded (UpgradeLegacyReplayStates, which steps `env`: it needs a Reset
// after), and a buffer saved without states loads (its steps cannot be
// relabeled).
Status LoadCheckpoint(const std::string& path, int64_t min_capacity, Env& env, LoopState* st,
                      std::mt19937_64* rng, SacAgent* agent,
                      std::unique_ptr<ReplayBuffer>* buffer) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError("cannot read " + path);
  Status s = ReadCheckpointHeader(path, in, st, rng);
  if (!s.ok()) return s;
  s = agent->Load(in);
  if (!s.ok()) return MakeError(path + ": " + s.error());
  auto rb = ReplayBuffer::Load(in, min_capacity);
  if (!rb) return MakeError(path + ": " + rb.error());
  if (rb->obs_dim() != agent->obs_dim() || rb->act_dim() != agent->act_dim())
    return MakeError(path + ": replay buffer dimensions do not match the agent");
  UpgradeLegacyReplayStates(env, &*rb);
  if (rb->state_dim() != 0 && rb->state_dim() != env.replay_state_size())
    return MakeError(path + ": the replay buffer's physics states do not fit this robot");
  *buffer = std::make_unique<ReplayBuffer>(std::move(*rb));
  return Status::Ok();
}

// keeps only the records at or before `step` (a resumed run re-emits the rest)
Status TruncateRecords(const std::string& path, int64_t step) {
  if (!FileExists(path)) return Status::Ok();
  auto text = ReadFile(path);
  if (!text) return Error{text.error()};
  std::istringstream in(*text);
  std::string line, kept;
  while (std::getline(in, line)) {
    auto j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded() || !j.is_object()) continue;  // a torn last line
    if (j.value("step", int64_t{0}) <= step) kept += line + "\n";
  }
  return WriteFileAtomic(path, kept);
}

// a fresh start keeps no TensorBoard curve of an earlier training
void RemoveEventFiles(const std::string& dir) {
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec))
    if (entry.path().filename().string().rfind(kEventFilePrefix, 0) == 0)
      std::filesystem::remove(entry.path(), ec);
}

PolicyInfo MakePolicyInfo(const SacConfig& c, const Env& env, int64_t step) {
  PolicyInfo info;
  info.obs_dim = env.obs_dim();
  info.act_dim = env.act_dim();
  info.hidden = c.hidden_size;
  info.log_std_min = c.log_std_min;
  info.log_std_max = c.log_std_max;
  info.action_low = env.action_low();
  info.action_high = env.action_high();
  info.robot = RobotId(env.spec());
  info.step = step;
  return info;
}

double Mean(const std::deque<double>& v) {
  if (v.empty()) return std::nan("");
  double s = 0;
  for (double x : v) s += x;
  return s / v.size();
}

// mean and spread of an evaluation round; `term_sums` adds up the episodes
void SummarizeEval(NamedSums term_sums, EvalRecord* rec) {
  const int n = static_cast<int>(rec->returns.size());
  if (n == 0) return;
  double s = 0, s2 = 0, sl = 0;
  for (int i = 0; i < n; ++i) s += rec->returns[i], sl += rec->lengths[i];
  rec->mean_return = s / n;
  for (double r : rec->returns) s2 += (r - rec->mean_return) * (r - rec->mean_return);
  rec->std_return = std::sqrt(s2 / n);
  rec->mean_length = sl / n;
  for (auto& [name, v] : term_sums) v /= n;
  rec->terms = std::move(term_sums);
}

}  // namespace

// Feeds one episode to two sinks: the term totals and the recorder.
class BothSinks final : public EpisodeSink {
 public:
  BothSinks(EpisodeSink* a, EpisodeSink* b) : a_(a), b_(b) {}
  void OnReset(const Env& env) override {
    a_->OnReset(env);
    b_->OnReset(env);
  }
  void OnStep(const Env& env, const double* action, const StepOutcome& outcome) override {
    a_->OnStep(env, action, outcome);
    b_->OnStep(env, action, outcome);
  }

 private:
  EpisodeSink *a_, *b_;
};

class SacTrainer::Impl {
 public:
  Impl(const SacConfig& config, Env& env, const TrainOptions& opt);
  Status Init();

  Result<std::vector<TrainingRecord>> Step();
  Result<EvalRecord> Evaluate();
  Status Checkpoint();
  bool finished() const { return cancelled_ || stopped_early_ || st_.step >= config_.total_steps; }
  TrainResult result() const;

 private:
  Status PrepareRunDirectory();
  void BeginEpisode();
  bool CollectStep();  // true when the step ended the episode
  void EndEpisode();
  void SampleBatch();
  void UpdateIfDue();
  void LogIfDue();
  Status EvaluateIfDue();
  Status KeepIfBest(const EvalRecord& rec);
  void Emit(const TrainingRecord& r);
  double Wall() const { return st_.wall_offset + Seconds(t_start_); }

  const SacConfig config_;
  Env& env_;
  const TrainOptions opt_;
  const bool files_;
  const std::string records_path_, agent_path_, policy_path_, best_policy_path_, best_eval_path_,
      best_agent_path_;
  const int obs_dim_, act_dim_;
  std::unique_ptr<Env> eval_env_;
  SacAgent agent_;
  const int64_t capacity_;
  std::unique_ptr<ReplayBuffer> buffer_;
  std::mt19937_64 rng_;
  LoopState st_;
  TrainResult best_;  // the evaluation fields of the result; the rest comes from st_

  // the training episode in progress
  TermTotals ep_terms_;
  EpisodeStepper stepper_;
  std::vector<float> a_;  // normalized action, as the buffer stores it
  std::vector<double> a_env_, obs_;
  std::uniform_real_distribution<float> uniform_{-1.f, 1.f};

  // the log interval and the records of the current step
  StatSums sums_;
  int64_t since_checkpoint_ = 0, log_steps_ = 0;
  // the checkpoints' cost (SacConfig::checkpoint_share)
  int64_t checkpoints_ = 0;
  double checkpoint_s_ = 0, last_checkpoint_s_ = 0;
  Clock::time_point last_checkpoint_end_ = Clock::now();
  bool CheckpointIsCheap() const;
  double log_eval_s_ = 0;  // evaluation time inside the log interval (excluded)
  Clock::time_point t_start_, log_t0_;
  Status write_status_ = Status::Ok();
  std::unique_ptr<EventFileWriter> events_;  // TensorBoard scalars of the records
  std::vector<TrainingRecord> emitted_;
  bool cancelled_ = false;
  bool stopped_early_ = false;
  // config.learning_starts, or 0 once a warm start brought experience along
  int64_t learning_starts_;
  std::optional<WarmStartResult> warm_start_;
  Status WarmStart();
  bool scoring_ = false;      // opt_.score_episodes works
  void ScoreRound(const std::vector<RecordedEpisode>& episodes, EvalRecord* rec);
  void CountSuccesses(const EvalRecord& rec, int episodes);
  void StopIfDone();
  bool Better(const EvalRecord& rec) const;
};

SacTrainer::Impl::Impl(const SacConfig& config, Env& env, const TrainOptions& opt)
    : config_(config),
      env_(env),
      opt_(opt),
      files_(!opt.out_dir.empty()),
      records_path_(opt.out_dir + "/" + kRecordsFile),
      agent_path_(opt.out_dir + "/" + kAgentFile),
      policy_path_(opt.out_dir + "/" + kPolicyFile),
      best_policy_path_(opt.out_dir + "/" + kBestPolicyFile),
      best_eval_path_(opt.out_dir + "/" + kBestEvalFile),
      best_agent_path_(opt.out_dir + "/" + kBestAgentFile),
      obs_dim_(env.obs_dim()),
      act_dim_(env.act_dim()),
      agent_(config, obs_dim_, act_dim_),
      capacity_(std::min<int64_t>(config.buffer_size,
                                  std::max<int64_t>(config.total_steps, config.batch_size))),
      buffer_(std::make_unique<ReplayBuffer>(capacity_, obs_dim_, act_dim_,
                                             env.replay_state_size())),
      rng_(SplitMix64(config.seed ^ 0x5ACull)),
      stepper_(env, &ep_terms_),
      a_(act_dim_),
      a_env_(act_dim_),
      obs_(obs_dim_),
      learning_starts_(config.learning_starts) {
  best_.last_eval_return = std::nan("");
  best_.best_eval_return = std::nan("");
  best_.best_eval_task_score = std::nan("");
  scoring_ = static_cast<bool>(opt.score_episodes);
}

Status SacTrainer::Impl::Init() {
  if (opt_.reward) env_.SetReward(opt_.reward);
  if (opt_.termination) env_.SetTermination(opt_.termination);
  if (config_.eval_interval > 0 && config_.eval_episodes > 0) {
    auto made = Env::Create(env_.spec());
    if (!made) return MakeError("cannot create the evaluation env: " + made.error());
    eval_env_ = std::move(*made);
    if (opt_.reward) eval_env_->SetReward(opt_.reward);
    if (opt_.termination) eval_env_->SetTermination(opt_.termination);
  }
  if (files_) {
    Status s = PrepareRunDirectory();
    if (!s.ok()) return s;
  }
  t_start_ = Clock::now();
  // a warm start is judged from where it starts: the inherited policy's
  // round at step 0 competes for the kept policy, so refining never hands the
  // judge something worse than the agent it started from
  if (warm_start_ && warm_start_->error.empty() && eval_env_ && st_.step == 0) {
    auto rec = Evaluate();
    if (!rec) return Error{rec.error()};
  }
  BeginEpisode();
  log_t0_ = Clock::now();
  return Status::Ok();
}

// restores or clears what a previous run left, and writes config.json
Status SacTrainer::Impl::PrepareRunDirectory() {
  Status s = MakeDirs(opt_.out_dir);
  if (!s.ok()) return s;
  std::error_code ec;
  if (opt_.resume && FileExists(agent_path_)) {
    s = LoadCheckpoint(agent_path_, capacity_, env_, &st_, &rng_, &agent_, &buffer_);
    if (!s.ok()) return s;
    // a resumed warm start takes no random steps either
    if (st_.learning_starts >= 0) learning_starts_ = st_.learning_starts;
    // and keeps the step size it refined with
    if (st_.learning_rate > 0) agent_.set_learning_rate(st_.learning_rate);
    // the final checkpoint of a training that stopped on success: killed
    // before anyone recorded the stop, it stays stopped
    StopIfDone();
    s = TruncateRecords(records_path_, st_.step);
    if (!s.ok()) return s;
  } else {
    std::filesystem::remove(records_path_, ec);
    RemoveEventFiles(opt_.out_dir);
    if (!opt_.warm_start_from.empty()) {
      // a failed warm start is not a failed training: it starts from scratch
      s = WarmStart();
      if (!s.ok()) {
        warm_start_ = WarmStartResult{opt_.warm_start_from};
        warm_start_->error = s.error();
      }
    }
  }
  // a new event file per process; after a resume it starts by telling
  // TensorBoard to drop what the old files logged after the checkpoint
  auto events = EventFileWriter::Create(opt_.out_dir);
  if (!events) return Error{events.error()};
  events_ = std::move(*events);
  if (st_.step > 0) {
    s = events_->WriteRestart(st_.step + 1);
    if (!s.ok()) return s;
  }
  nlohmann::json cj = {{"sac", config_.ToJson()},
                       {"robot", RobotId(env_.spec())},
                       {"obs_dim", obs_dim_},
                       {"act_dim", act_dim_},
                       // what sac.matmul ("auto") resolved to on this machine
                       {"matmul", config_.MatmulInUse()}};
  s = WriteJsonAtomic(opt_.out_dir + "/" + kConfigFile, cj);
  if (!s.ok()) return s;
  if (opt_.resume) {
    // the best so far survives a resume (it may come from after the
    // checkpoint's step: it is still a policy that was evaluated)
    if (auto best = ReadJson(best_eval_path_); best.ok() && FileExists(best_policy_path_)) {
      best_.best_eval_return = best->value("mean_return", std::nan(""));
      best_.best_eval_step = best->value("step", int64_t{-1});
      best_.best_eval_task_score = best->value("task_score", std::nan(""));
    }
  } else {
    // a fresh start keeps nothing of an earlier training: a stale
    // checkpoint would let a later --resume continue the old one
    for (const std::string& p :
         {best_policy_path_, best_eval_path_, best_agent_path_, agent_path_, policy_path_})
      std::filesystem::remove(p, ec);
  }
  return Status::Ok();
}

// The source's agent and buffer, the buffer relabeled under this run's
// reward; loaded into new objects first, so a failure leaves a fresh start.
Status SacTrainer::Impl::WarmStart() {
  LoopState source_state;
  std::mt19937_64 source_rng;
  SacAgent agent(config_, obs_dim_, act_dim_);
  std::unique_ptr<ReplayBuffer> buffer;
  Status s =
      LoadCheckpoint(opt_.warm_start_from, 0, env_, &source_state, &source_rng, &agent, &buffer);
  if (!s.ok()) return s;
  const bool best_agent = !opt_.warm_start_agent.empty() && FileExists(opt_.warm_start_agent);
  if (best_agent) {
    std::ifstream in(opt_.warm_start_agent, std::ios::binary);
    s = agent.Load(in);
    if (!s.ok()) return MakeError(opt_.warm_start_agent + ": " + s.error());
  }
  auto relabeled = RelabelBuffer(env_, buffer.get());
  if (!relabeled) return Error{relabeled.error()};
  const double learning_rate = config_.EffectiveWarmLearningRate();
  agent.set_learning_rate(learning_rate);
  buffer->Grow(std::min<int64_t>(config_.buffer_size, buffer->size() + config_.total_steps));
  agent_ = std::move(agent);
  buffer_ = std::move(buffer);
  learning_starts_ = 0;
  st_.learning_rate = learning_rate;
  warm_start_ = WarmStartResult{opt_.warm_start_from, source_state.step, best_agent, *relabeled};
  warm_start_->learning_rate = learning_rate;
  const auto t0 = Clock::now();
  for (int64_t i = 0; i < config_.warm_critic_updates; ++i) {
    SampleBatch();
    agent_.UpdateCritics();
  }
  warm_start_->critic_updates = config_.warm_critic_updates;
  warm_start_->critic_s = Seconds(t0);
  return Status::Ok();
}

// every training episode is seeded from (seed, episode index), so a resumed
// run replays the same resets
void SacTrainer::Impl::BeginEpisode() {
  const double* o = stepper_.Begin(EpisodeSeed(config_.seed, st_.episodes));
  std::copy(o, o + obs_dim_, obs_.begin());
}

Result<std::vector<TrainingRecord>> SacTrainer::Impl::Step() {
  emitted_.clear();
  if (opt_.cancel && opt_.cancel->load()) {
    cancelled_ = true;
    return std::move(emitted_);
  }
  if (opt_.pause_hook) opt_.pause_hook();
  const bool episode_end = CollectStep();
  UpdateIfDue();
  LogIfDue();
  Status s = EvaluateIfDue();
  if (!s.ok()) return Error{s.error()};
  // periodic checkpoints sit at episode boundaries so resuming is exact
  if (episode_end && config_.checkpoint_interval > 0 &&
      since_checkpoint_ >= config_.checkpoint_interval && CheckpointIsCheap()) {
    s = Checkpoint();
    if (!s.ok()) return Error{s.error()};
    since_checkpoint_ = 0;
  }
  if (!write_status_.ok()) return Error{write_status_.error()};
  return std::move(emitted_);
}

bool SacTrainer::Impl::CollectStep() {
  // action: uniform before learning_starts (SB3 samples the action space)
  if (st_.step < learning_starts_) {
    for (int j = 0; j < act_dim_; ++j) a_[j] = uniform_(rng_);
  } else {
    agent_.Act(obs_.data(), /*deterministic=*/false, a_.data());
  }
  UnscaleAction(a_.data(), env_.action_low().data(), env_.action_high().data(), act_dim_,
                a_env_.data());
  StepOutcome out = stepper_.Step(a_env_.data());
  ++st_.step;
  ++log_steps_;
  ++since_checkpoint_;
  const double* next = env_.observation();
  // done excludes truncation (SB3's handle_timeout_termination)
  buffer_->Add(obs_.data(), next, a_.data(), out.reward, out.terminated, env_.replay_state());
  if (!stepper_.done()) {
    std::copy(next, next + obs_dim_, obs_.begin());
    return false;
  }
  EndEpisode();
  return true;
}

void SacTrainer::Impl::EndEpisode() {
  const RolloutResult& ep = stepper_.result();
  EpisodeRecord rec;
  rec.step = st_.step;
  rec.episode = st_.episodes;
  rec.ret = ep.ret;
  rec.length = ep.length;
  rec.terminated = ep.terminated;
  rec.terms = ep_terms_.sums();
  rec.wall_s = Wall();
  Emit(rec);
  st_.recent.push_back(ep.ret);
  if (st_.recent.size() > 10) st_.recent.pop_front();
  ++st_.episodes;
  BeginEpisode();
}

// the next gradient step's batch, drawn into the agent's batch arrays
void SacTrainer::Impl::SampleBatch() {
  buffer_->Sample(rng_, agent_.batch_size(), agent_.batch_obs(), agent_.batch_next_obs(),
                  agent_.batch_action(), agent_.batch_reward(), agent_.batch_done());
}

void SacTrainer::Impl::UpdateIfDue() {
  if (st_.step <= learning_starts_ || st_.step % config_.train_freq != 0) return;
  for (int g = 0; g < config_.gradient_steps; ++g) {
    auto t0 = Clock::now();
    SampleBatch();
    SacUpdateStats s = agent_.Update();
    sums_.Add(s, Seconds(t0));
  }
}

void SacTrainer::Impl::LogIfDue() {
  if (config_.log_interval <= 0 || st_.step % config_.log_interval != 0) return;
  double secs = Seconds(log_t0_) - log_eval_s_;
  LogRecord rec;
  rec.step = st_.step;
  rec.updates = agent_.num_updates();
  if (sums_.n > 0) {
    rec.critic_loss = sums_.critic / sums_.n;
    rec.actor_loss = sums_.actor / sums_.n;
    rec.ent_coef = sums_.alpha / sums_.n;
    rec.ent_coef_loss = sums_.alpha_loss / sums_.n;
    rec.entropy = sums_.entropy / sums_.n;
    rec.update_ms = 1e3 * sums_.update_s / sums_.n;
  } else {
    rec.ent_coef = std::exp(agent_.log_ent_coef());
  }
  rec.env_steps_per_s = secs > 0 ? log_steps_ / secs : 0;
  rec.updates_per_s = secs > 0 ? sums_.n / secs : 0;
  rec.recent_return = Mean(st_.recent);
  rec.wall_s = Wall();
  Emit(rec);
  sums_ = StatSums();
  log_steps_ = 0;
  log_eval_s_ = 0;
  log_t0_ = Clock::now();
}

// periodically, and always at the last step: a short run's only periodic
// evaluation may be the untrained policy's, and the final policy must
// compete for policy_best.bin
Status SacTrainer::Impl::EvaluateIfDue() {
  if (!eval_env_ || (st_.step % config_.eval_interval != 0 && st_.step != config_.total_steps))
    return Status::Ok();
  auto t0 = Clock::now();
  auto rec = Evaluate();
  if (!rec) return Error{rec.error()};
  log_eval_s_ += Seconds(t0);
  return Status::Ok();
}

Result<EvalRecord> SacTrainer::Impl::Evaluate() {
  if (!eval_env_) return MakeError("evaluation is off (eval_interval or eval_episodes is 0)");
  std::vector<float> normalized(act_dim_);
  ActionSource actor = [&](const double* obs, double* action) {
    agent_.Act(obs, /*deterministic=*/true, normalized.data());
    UnscaleAction(normalized.data(), env_.action_low().data(), env_.action_high().data(), act_dim_,
                  action);
  };
  RolloutLimits limits;
  limits.cancel = opt_.cancel;
  EvalRecord rec;
  rec.step = st_.step;
  TermTotals terms;
  EpisodeRecorder recorder;
  BothSinks sinks(&terms, &recorder);
  NamedSums term_sums;
  std::vector<RecordedEpisode> episodes;
  // episodes [from, to) of this round, each with its own seed
  auto run_episodes = [&](int from, int to) {
    for (int k = from; k < to; ++k) {
      RolloutResult ep = Rollout(*eval_env_, actor, EvalSeed(config_.seed, st_.eval_rounds, k),
                                 scoring_ ? static_cast<EpisodeSink*>(&sinks) : &terms, limits);
      rec.returns.push_back(ep.ret);
      rec.lengths.push_back(ep.length);
      for (const auto& [name, v] : terms.sums()) AddNamed(name, v, &term_sums);
      if (scoring_) episodes.push_back(recorder.TakeEpisode());
    }
    SummarizeEval(term_sums, &rec);
    if (scoring_) ScoreRound(episodes, &rec);
  };
  run_episodes(0, config_.eval_episodes);
  // a round that would be kept is scored on more episodes before it is: the
  // best of many five-episode scores is mostly the luckiest one
  if (config_.confirm_episodes > 0 && Better(rec) && !(opt_.cancel && opt_.cancel->load())) {
    rec.confirmed = true;
    run_episodes(config_.eval_episodes, config_.eval_episodes + config_.confirm_episodes);
  }
  ++st_.eval_rounds;
  if (scoring_) CountSuccesses(rec, static_cast<int>(rec.returns.size()));
  rec.wall_s = Wall();
  best_.last_eval_return = rec.mean_return;
  Status s = KeepIfBest(rec);
  if (!s.ok()) return Error{s.error()};
  Emit(rec);
  return rec;
}

// The task's own score of the round's episodes (a failing score turns
// scoring off for the rest of the training).
void SacTrainer::Impl::ScoreRound(const std::vector<RecordedEpisode>& episodes, EvalRecord* rec) {
  auto scored = opt_.score_episodes(episodes);
  if (!scored) {
    scoring_ = false;
    best_.scoring_error = scored.error();
    rec->task_score = std::nan("");
    rec->successes = -1;
    return;
  }
  rec->task_score = scored->task_score;
  rec->successes = scored->successes;
}

// Whether the task is done: every episode of the round succeeded,
// `stop_after_successes` rounds in a row.
void SacTrainer::Impl::CountSuccesses(const EvalRecord& rec, int episodes) {
  const bool all = rec.successes == episodes && episodes > 0;
  st_.successful_evals = all ? st_.successful_evals + 1 : 0;
  StopIfDone();
}

void SacTrainer::Impl::StopIfDone() {
  // a rule met at the last step stops nothing: the budget is spent anyway
  if (opt_.stop_after_successes > 0 && st_.successful_evals >= opt_.stop_after_successes &&
      st_.step < config_.total_steps) {
    stopped_early_ = true;
    best_.stop_reason = fmt::format(
        "every evaluation episode did the task in {} evaluations in a row", st_.successful_evals);
  }
}

// with task scores: the higher task_score, then the higher return; else the
// higher return
bool SacTrainer::Impl::Better(const EvalRecord& rec) const {
  if (!std::isfinite(rec.mean_return)) return false;
  if (std::isfinite(rec.task_score)) {
    if (!std::isfinite(best_.best_eval_task_score)) return true;
    if (rec.task_score > best_.best_eval_task_score + 1e-9) return true;
    if (rec.task_score < best_.best_eval_task_score - 1e-9) return false;
  }
  return !std::isfinite(best_.best_eval_return) || rec.mean_return > best_.best_eval_return;
}

// the best evaluation's actor is kept, as SB3's EvalCallback keeps best_model
// (by the task's score when the evaluation function scored the rounds)
Status SacTrainer::Impl::KeepIfBest(const EvalRecord& rec) {
  if (!Better(rec)) return Status::Ok();
  best_.best_eval_return = rec.mean_return;
  best_.best_eval_task_score = rec.task_score;
  best_.best_eval_step = rec.step;
  if (!files_) return Status::Ok();
  Status s = Policy::Save(best_policy_path_, MakePolicyInfo(config_, env_, st_.step),
                          agent_.actor_params());
  if (!s.ok()) return s;
  s = WriteStreamAtomic(best_agent_path_, [&](std::ostream& out) { agent_.Save(out); });
  if (!s.ok()) return s;
  nlohmann::json best{{"step", rec.step}, {"mean_return", rec.mean_return}};
  if (std::isfinite(rec.task_score)) best["task_score"] = rec.task_score;
  return WriteJsonAtomic(best_eval_path_, best);
}

bool SacTrainer::Impl::CheckpointIsCheap() const {
  if (config_.checkpoint_share <= 0) return true;
  const double since = std::chrono::duration<double>(Clock::now() - last_checkpoint_end_).count();
  return last_checkpoint_s_ <= config_.checkpoint_share * since;
}

Status SacTrainer::Impl::Checkpoint() {
  if (!files_) return Status::Ok();
  const Clock::time_point t0 = Clock::now();
  st_.wall_offset = Wall();
  st_.learning_starts = learning_starts_;
  t_start_ = t0;  // the offset now holds the time so far
  // streamed: a humanoid buffer of a million steps is about 3 GB
  Status s = WriteStreamAtomic(
      agent_path_, [&](std::ostream& out) { SaveCheckpoint(st_, rng_, agent_, *buffer_, out); });
  if (!s.ok()) return s;
  s = Policy::Save(policy_path_, MakePolicyInfo(config_, env_, st_.step), agent_.actor_params());
  last_checkpoint_end_ = Clock::now();
  last_checkpoint_s_ = std::chrono::duration<double>(last_checkpoint_end_ - t0).count();
  checkpoint_s_ += last_checkpoint_s_;
  ++checkpoints_;
  return s;
}

void SacTrainer::Impl::Emit(const TrainingRecord& r) {
  if (files_ && write_status_.ok())
    write_status_ = AppendLine(records_path_, RecordToJson(r).dump());
  if (events_ && write_status_.ok()) write_status_ = events_->Write(r);
  if (opt_.listener) opt_.listener(r);
  emitted_.push_back(r);
}

TrainResult SacTrainer::Impl::result() const {
  TrainResult r = best_;
  r.cancelled = cancelled_;
  r.stopped_early = stopped_early_;
  r.checkpoints = checkpoints_;
  r.checkpoint_s = checkpoint_s_;
  r.steps = st_.step;
  r.episodes = st_.episodes;
  r.updates = agent_.num_updates();
  r.learning_rate = agent_.config().learning_rate;
  r.wall_s = Wall();
  r.warm_start = warm_start_;
  return r;
}

Result<std::unique_ptr<SacTrainer>> SacTrainer::Create(const SacConfig& config, Env& env,
                                                       const TrainOptions& options) {
  Status valid = config.Validate();
  if (!valid.ok()) return Error{valid.error()};
  if (env.obs_dim() <= 0 || env.act_dim() <= 0)
    return MakeError("the robot has no observation or no actuators");
  auto impl = std::make_unique<Impl>(config, env, options);
  Status s = impl->Init();
  if (!s.ok()) return Error{s.error()};
  return std::unique_ptr<SacTrainer>(new SacTrainer(std::move(impl)));
}

SacTrainer::SacTrainer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SacTrainer::~SacTrainer() = default;

Result<TrainResult> SacTrainer::Run() {
  while (!finished()) {
    auto step = Step();
    if (!step) return Error{step.error()};
  }
  Status s = Checkpoint();
  if (!s.ok()) return Error{s.error()};
  return result();
}

Result<std::vector<TrainingRecord>> SacTrainer::Step() { return impl_->Step(); }
Result<EvalRecord> SacTrainer::Evaluate() { return impl_->Evaluate(); }
Status SacTrainer::Checkpoint() { return impl_->Checkpoint(); }
bool SacTrainer::finished() const { return impl_->finished(); }
TrainResult SacTrainer::result() const { return impl_->result(); }

Result<TrainResult> Train(const SacConfig& config, Env& env, const TrainOptions& options) {
  auto trainer = SacTrainer::Create(config, env, options);
  if (!trainer) return Error{trainer.error()};
  return (*trainer)->Run();
}

Result<int64_t> CheckpointStep(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError("cannot read " + path);
  LoopState st;
  std::mt19937_64 rng;
  Status s = ReadCheckpointHeader(path, in, &st, &rng);
  if (!s.ok()) return Error{s.error()};
  return st.step;
}

Result<std::vector<RolloutResult>> RolloutPolicyFile(const std::string& policy_path, Env& env,
                                                     int episodes, uint64_t seed,
                                                     const PolicyEpisodeCallback& after_episode,
                                                     EpisodeSink* sink) {
  auto policy = Policy::Load(policy_path);
  if (!policy) return Error{policy.error()};
  if (policy->obs_dim() != env.obs_dim() || policy->act_dim() != env.act_dim())
    return MakeError(policy_path + " does not fit this robot (obs " +
                     std::to_string(policy->obs_dim()) + " vs " + std::to_string(env.obs_dim()) +
                     ", act " + std::to_string(policy->act_dim()) + " vs " +
                     std::to_string(env.act_dim()) + ")");
  ActionSource actor = [&](const double* obs, double* action) {
    policy->Act(obs, /*deterministic=*/true, action);
  };
  std::vector<RolloutResult> results;
  // the first evaluation round's seeds, as the trainer's periodic evaluation
  for (int k = 0; k < episodes; ++k) {
    results.push_back(Rollout(env, actor, EvalSeed(seed, 0, k), sink));
    if (after_episode) {
      Status s = after_episode(k, results.back());
      if (!s.ok()) return Error{s.error()};
    }
  }
  return results;
}

Result<std::vector<double>> EvaluatePolicyFile(const std::string& policy_path, Env& env,
                                               int episodes, uint64_t seed) {
  auto results = RolloutPolicyFile(policy_path, env, episodes, seed);
  if (!results) return Error{results.error()};
  std::vector<double> returns;
  for (const RolloutResult& r : *results) returns.push_back(r.ret);
  return returns;
}

}  // namespace aro
