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
#include <sstream>

#include "core/common/fs.h"
#include "core/rl/policy.h"
#include "core/rl/replay_buffer.h"
#include "core/rl/sac_agent.h"

namespace aro {
namespace {

using Clock = std::chrono::steady_clock;
constexpr char kCheckpointMagic[4] = {'A', 'C', 'K', '1'};

uint64_t SplitMix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
uint64_t EpisodeSeed(uint64_t seed, int64_t episode) {
  return SplitMix(SplitMix(seed) ^ static_cast<uint64_t>(episode));
}
uint64_t EvalSeed(uint64_t seed, int64_t round, int k) {
  return SplitMix(SplitMix(seed ^ 0xE7A1ull) ^ (static_cast<uint64_t>(round) << 20) ^ k);
}

// running sums of named terms, in first-seen order
void AddTerms(const RewardTerms& terms, NamedValues* sums) {
  for (int i = 0; i < terms.count(); ++i) {
    const char* name = terms.name(i);
    auto it = std::find_if(sums->begin(), sums->end(),
                           [&](const auto& p) { return p.first == name; });
    if (it == sums->end())
      sums->emplace_back(name, terms.value(i));
    else
      it->second += terms.value(i);
  }
}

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
                      {"recent", std::vector<double>(st.recent.begin(), st.recent.end())},
                      {"wall_s", st.wall_offset},
                      {"rng", rs.str()}};
  std::string header = h.dump();
  out.write(kCheckpointMagic, 4);
  uint32_t len = static_cast<uint32_t>(header.size());
  out.write(reinterpret_cast<const char*>(&len), 4);
  out << header;
  agent.Save(out);
  buffer.Save(out);
}

Status LoadCheckpoint(const std::string& path, int64_t min_capacity, LoopState* st,
                      std::mt19937_64* rng, SacAgent* agent,
                      std::unique_ptr<ReplayBuffer>* buffer) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError("cannot read " + path);
  char magic[4];
  uint32_t len = 0;
  if (!in.read(magic, 4) || std::memcmp(magic, kCheckpointMagic, 4) != 0 ||
      !in.read(reinterpret_cast<char*>(&len), 4) || len > (1u << 24))
    return MakeError(path + " is not an aro agent checkpoint");
  std::string header(len, '\0');
  if (!in.read(header.data(), len)) return MakeError(path + " is truncated");
  auto h = nlohmann::json::parse(header, nullptr, /*allow_exceptions=*/false);
  if (h.is_discarded()) return MakeError(path + " has a malformed header");
  try {
    st->step = h.at("step").get<int64_t>();
    st->episodes = h.at("episodes").get<int64_t>();
    st->eval_rounds = h.at("eval_rounds").get<int64_t>();
    auto recent = h.at("recent").get<std::vector<double>>();
    st->recent.assign(recent.begin(), recent.end());
    st->wall_offset = h.at("wall_s").get<double>();
    std::istringstream rs(h.at("rng").get<std::string>());
    rs >> *rng;
    if (!rs) return MakeError(path + " has a bad generator state");
  } catch (const nlohmann::json::exception& e) {
    return MakeError(path + " has a bad header: " + e.what());
  }
  Status s = agent->Load(in);
  if (!s.ok()) return MakeError(path + ": " + s.error());
  auto rb = ReplayBuffer::Load(in, min_capacity);
  if (!rb) return MakeError(path + ": " + rb.error());
  if (rb->obs_dim() != agent->obs_dim() || rb->act_dim() != agent->act_dim())
    return MakeError(path + ": replay buffer dimensions do not match the agent");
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

PolicyInfo MakePolicyInfo(const SacConfig& c, const Env& env, int64_t step) {
  PolicyInfo info;
  info.obs_dim = env.obs_dim();
  info.act_dim = env.act_dim();
  info.hidden = c.hidden_size;
  info.log_std_min = c.log_std_min;
  info.log_std_max = c.log_std_max;
  info.action_low = env.action_low();
  info.action_high = env.action_high();
  info.robot = env.spec().generic ? env.spec().mjcf_path : env.spec().name;
  info.step = step;
  return info;
}

double Mean(const std::deque<double>& v) {
  if (v.empty()) return std::nan("");
  double s = 0;
  for (double x : v) s += x;
  return s / v.size();
}

}  // namespace

Result<TrainResult> Train(const SacConfig& config, Env& env, const TrainOptions& opt) {
  Status valid = config.Validate();
  if (!valid.ok()) return Error{valid.error()};
  const int O = env.obs_dim(), A = env.act_dim();
  if (O <= 0 || A <= 0) return MakeError("the robot has no observation or no actuators");
  if (opt.reward) env.SetReward(opt.reward);
  if (opt.termination) env.SetTermination(opt.termination);

  std::unique_ptr<Env> eval_env;
  if (config.eval_interval > 0 && config.eval_episodes > 0) {
    auto made = Env::Create(env.spec());
    if (!made) return MakeError("cannot create the evaluation env: " + made.error());
    eval_env = std::move(*made);
    if (opt.reward) eval_env->SetReward(opt.reward);
    if (opt.termination) eval_env->SetTermination(opt.termination);
  }

  const bool files = !opt.out_dir.empty();
  const std::string records_path = opt.out_dir + "/" + kRecordsFile;
  const std::string agent_path = opt.out_dir + "/" + kAgentFile;
  const std::string policy_path = opt.out_dir + "/" + kPolicyFile;
  if (files) {
    Status s = MakeDirs(opt.out_dir);
    if (!s.ok()) return Error{s.error()};
  }

  SacAgent agent(config, O, A);
  const int64_t capacity =
      std::min<int64_t>(config.buffer_size, std::max<int64_t>(config.total_steps, config.batch_size));
  auto buffer = std::make_unique<ReplayBuffer>(capacity, O, A);
  std::mt19937_64 rng(SplitMix(config.seed ^ 0x5ACull));
  LoopState st;

  if (files && opt.resume && FileExists(agent_path)) {
    Status s = LoadCheckpoint(agent_path, capacity, &st, &rng, &agent, &buffer);
    if (!s.ok()) return Error{s.error()};
    s = TruncateRecords(records_path, st.step);
    if (!s.ok()) return Error{s.error()};
  } else if (files) {
    std::error_code ec;
    std::filesystem::remove(records_path, ec);
  }
  if (files) {
    nlohmann::json cj = {{"sac", config.ToJson()},
                         {"robot", env.spec().generic ? env.spec().mjcf_path : env.spec().name},
                         {"obs_dim", O},
                         {"act_dim", A}};
    Status s = WriteJsonAtomic(opt.out_dir + "/" + kConfigFile, cj);
    if (!s.ok()) return Error{s.error()};
  }

  auto t_start = Clock::now();
  auto wall = [&] {
    return st.wall_offset + std::chrono::duration<double>(Clock::now() - t_start).count();
  };
  Status write_status = Status::Ok();
  auto emit = [&](const Record& r) {
    if (files && write_status.ok()) write_status = AppendLine(records_path, RecordToJson(r).dump());
    if (opt.listener) opt.listener(r);
  };
  auto checkpoint = [&]() -> Status {
    if (!files) return Status::Ok();
    st.wall_offset = wall();
    t_start = Clock::now();  // the offset now holds the time so far
    // streamed: a humanoid buffer of a million steps is about 3 GB
    Status s = WriteStreamAtomic(
        agent_path, [&](std::ostream& out) { SaveCheckpoint(st, rng, agent, *buffer, out); });
    if (!s.ok()) return s;
    return Policy::Save(policy_path, MakePolicyInfo(config, env, st.step), agent.actor_params());
  };

  const std::vector<double>& low = env.action_low();
  const std::vector<double>& high = env.action_high();
  std::vector<float> a(A);
  std::vector<double> a_env(A), obs(O);
  std::uniform_real_distribution<float> uniform(-1.f, 1.f);

  auto reset = [&] {
    env.Seed(EpisodeSeed(config.seed, st.episodes));
    const double* o = env.Reset();
    std::copy(o, o + O, obs.begin());
  };

  auto evaluate = [&]() {
    EvalRecord rec;
    rec.step = st.step;
    std::vector<NamedValues> per_episode;
    for (int k = 0; k < config.eval_episodes; ++k) {
      eval_env->Seed(EvalSeed(config.seed, st.eval_rounds, k));
      const double* o = eval_env->Reset();
      std::vector<double> eo(o, o + O);
      std::vector<float> ea(A);
      std::vector<double> eae(A);
      double ret = 0;
      int len = 0;
      NamedValues terms;
      while (true) {
        agent.Act(eo.data(), /*deterministic=*/true, ea.data());
        UnscaleAction(ea.data(), low.data(), high.data(), A, eae.data());
        StepOutcome out = eval_env->Step(eae.data());
        ret += out.reward;
        ++len;
        AddTerms(eval_env->last_terms(), &terms);
        if (out.terminated || out.truncated) break;
        const double* no = eval_env->observation();
        std::copy(no, no + O, eo.begin());
        if (opt.cancel && opt.cancel->load()) break;
      }
      rec.returns.push_back(ret);
      rec.lengths.push_back(len);
      per_episode.push_back(std::move(terms));
    }
    ++st.eval_rounds;
    int n = static_cast<int>(rec.returns.size());
    if (n > 0) {
      double s = 0, s2 = 0, sl = 0;
      for (int i = 0; i < n; ++i) s += rec.returns[i], sl += rec.lengths[i];
      rec.mean_return = s / n;
      for (double r : rec.returns) s2 += (r - rec.mean_return) * (r - rec.mean_return);
      rec.std_return = std::sqrt(s2 / n);
      rec.mean_length = sl / n;
      NamedValues sums;
      for (const auto& terms : per_episode)
        for (const auto& [name, v] : terms) {
          auto it = std::find_if(sums.begin(), sums.end(),
                                 [&](const auto& p) { return p.first == name; });
          if (it == sums.end()) sums.emplace_back(name, v);
          else it->second += v;
        }
      for (auto& [name, v] : sums) v /= n;
      rec.terms = std::move(sums);
    }
    rec.wall_s = wall();
    return rec;
  };

  TrainResult result;
  result.last_eval_return = std::nan("");
  result.best_eval_return = std::nan("");
  const std::string best_policy_path = opt.out_dir + "/" + kBestPolicyFile;
  const std::string best_eval_path = opt.out_dir + "/" + kBestEvalFile;
  if (files && opt.resume) {
    // the best so far survives a resume (it may come from after the
    // checkpoint's step: it is still a policy that was evaluated)
    if (auto best = ReadJson(best_eval_path); best.ok() && FileExists(best_policy_path)) {
      result.best_eval_return = best->value("mean_return", std::nan(""));
      result.best_eval_step = best->value("step", int64_t{-1});
    }
  } else if (files) {
    std::error_code ec;
    std::filesystem::remove(best_policy_path, ec);
    std::filesystem::remove(best_eval_path, ec);
  }
  reset();
  double ep_return = 0;
  int ep_len = 0;
  NamedValues ep_terms;
  StatSums sums;
  int64_t since_checkpoint = 0;
  int64_t log_steps = 0;
  double log_eval_s = 0;  // evaluation time inside the log interval (excluded)
  auto log_t0 = Clock::now();

  while (st.step < config.total_steps) {
    if (opt.cancel && opt.cancel->load()) {
      result.cancelled = true;
      break;
    }
    if (opt.pause_hook) opt.pause_hook();

    // action: uniform before learning_starts (SB3 samples the action space)
    if (st.step < config.learning_starts) {
      for (int j = 0; j < A; ++j) a[j] = uniform(rng);
    } else {
      agent.Act(obs.data(), /*deterministic=*/false, a.data());
    }
    UnscaleAction(a.data(), low.data(), high.data(), A, a_env.data());
    StepOutcome out = env.Step(a_env.data());
    ++st.step;
    ++log_steps;
    ++since_checkpoint;
    const double* next = env.observation();
    // done excludes truncation (SB3's handle_timeout_termination)
    buffer->Add(obs.data(), next, a.data(), out.reward, out.terminated);
    ep_return += out.reward;
    ++ep_len;
    AddTerms(env.last_terms(), &ep_terms);

    bool episode_end = out.terminated || out.truncated;
    if (episode_end) {
      EpisodeRecord rec;
      rec.step = st.step;
      rec.episode = st.episodes;
      rec.ret = ep_return;
      rec.length = ep_len;
      rec.terminated = out.terminated;
      rec.terms = std::move(ep_terms);
      rec.wall_s = wall();
      emit(rec);
      st.recent.push_back(ep_return);
      if (st.recent.size() > 10) st.recent.pop_front();
      ++st.episodes;
      ep_return = 0;
      ep_len = 0;
      ep_terms.clear();
      reset();
    } else {
      std::copy(next, next + O, obs.begin());
    }

    if (st.step > config.learning_starts && st.step % config.train_freq == 0) {
      for (int g = 0; g < config.gradient_steps; ++g) {
        auto t0 = Clock::now();
        buffer->Sample(rng, agent.batch_size(), agent.batch_obs(), agent.batch_next_obs(),
                       agent.batch_action(), agent.batch_reward(), agent.batch_done());
        SacUpdateStats s = agent.Update();
        sums.Add(s, std::chrono::duration<double>(Clock::now() - t0).count());
      }
    }

    if (config.log_interval > 0 && st.step % config.log_interval == 0) {
      double secs = std::chrono::duration<double>(Clock::now() - log_t0).count() - log_eval_s;
      LogRecord rec;
      rec.step = st.step;
      rec.updates = agent.num_updates();
      if (sums.n > 0) {
        rec.critic_loss = sums.critic / sums.n;
        rec.actor_loss = sums.actor / sums.n;
        rec.ent_coef = sums.alpha / sums.n;
        rec.ent_coef_loss = sums.alpha_loss / sums.n;
        rec.entropy = sums.entropy / sums.n;
        rec.update_ms = 1e3 * sums.update_s / sums.n;
      } else {
        rec.ent_coef = std::exp(agent.log_ent_coef());
      }
      rec.env_steps_per_s = secs > 0 ? log_steps / secs : 0;
      rec.updates_per_s = secs > 0 ? sums.n / secs : 0;
      rec.recent_return = Mean(st.recent);
      rec.wall_s = wall();
      emit(rec);
      sums = StatSums();
      log_steps = 0;
      log_eval_s = 0;
      log_t0 = Clock::now();
    }

    if (eval_env && st.step % config.eval_interval == 0) {
      auto t0 = Clock::now();
      EvalRecord rec = evaluate();
      result.last_eval_return = rec.mean_return;
      if (std::isfinite(rec.mean_return) &&
          (!std::isfinite(result.best_eval_return) || rec.mean_return > result.best_eval_return)) {
        result.best_eval_return = rec.mean_return;
        result.best_eval_step = rec.step;
        if (files) {
          Status s = Policy::Save(best_policy_path, MakePolicyInfo(config, env, st.step),
                                  agent.actor_params());
          if (s.ok())
            s = WriteJsonAtomic(best_eval_path,
                                {{"step", rec.step}, {"mean_return", rec.mean_return}});
          if (!s.ok()) return Error{s.error()};
        }
      }
      emit(rec);
      log_eval_s += std::chrono::duration<double>(Clock::now() - t0).count();
    }

    // periodic checkpoints sit at episode boundaries so resuming is exact
    if (episode_end && config.checkpoint_interval > 0 &&
        since_checkpoint >= config.checkpoint_interval) {
      Status s = checkpoint();
      if (!s.ok()) return Error{s.error()};
      since_checkpoint = 0;
    }
    if (!write_status.ok()) return Error{write_status.error()};
  }

  Status s = checkpoint();
  if (!s.ok()) return Error{s.error()};
  result.steps = st.step;
  result.episodes = st.episodes;
  result.updates = agent.num_updates();
  result.wall_s = wall();
  return result;
}

Result<std::vector<double>> EvaluatePolicyFile(const std::string& policy_path, Env& env,
                                               int episodes, uint64_t seed) {
  auto policy = Policy::Load(policy_path);
  if (!policy) return Error{policy.error()};
  if (policy->obs_dim() != env.obs_dim() || policy->act_dim() != env.act_dim())
    return MakeError(policy_path + " does not fit this robot (obs " +
                     std::to_string(policy->obs_dim()) + " vs " + std::to_string(env.obs_dim()) +
                     ", act " + std::to_string(policy->act_dim()) + " vs " +
                     std::to_string(env.act_dim()) + ")");
  std::vector<double> returns;
  std::vector<double> obs(env.obs_dim()), act(env.act_dim());
  for (int k = 0; k < episodes; ++k) {
    env.Seed(EvalSeed(seed, 0, k));
    const double* o = env.Reset();
    double ret = 0;
    while (true) {
      std::copy(o, o + env.obs_dim(), obs.begin());
      policy->Act(obs.data(), /*deterministic=*/true, act.data());
      StepOutcome out = env.Step(act.data());
      ret += out.reward;
      if (out.terminated || out.truncated) break;
      o = env.observation();
    }
    returns.push_back(ret);
  }
  return returns;
}

}  // namespace aro
