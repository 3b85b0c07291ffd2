#include "core/sim/rollout.h"

#include <algorithm>
#include <random>

namespace aro {
ActionSource UniformRandomActions(const Env& env, Rng* rng) {
  return [low = env.action_low(), high = env.action_high(), rng](const double*, double* action) {
    for (size_t i = 0; i < low.size(); ++i) {
      std::uniform_real_distribution<double> u(low[i], high[i]);
      action[i] = u(*rng);
    }
  };
}

ActionSource ZeroActions(int act_dim) {
  return [act_dim](const double*, double* action) { std::fill(action, action + act_dim, 0.0); };
}

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

uint64_t EpisodeSeed(uint64_t base, uint64_t index) { return SplitMix64(SplitMix64(base) ^ index); }

void AddNamed(std::string_view name, double value, NamedSums* sums) {
  auto it =
      std::find_if(sums->begin(), sums->end(), [&](const auto& p) { return p.first == name; });
  if (it == sums->end())
    sums->emplace_back(std::string(name), value);
  else
    it->second += value;
}

void EpisodeRecorder::OnReset(const Env& env) {
  const RobotSpec& spec = env.spec();
  episode_ = RecordedEpisode();
  episode_.robot = spec.generic ? spec.mjcf_path : spec.name;
  episode_.dt = env.dt();
  episode_.nq = env.model()->nq;
  episode_.nv = env.model()->nv;
  episode_.nu = env.model()->nu;
  PushState(env);
}

void EpisodeRecorder::OnStep(const Env& env, const double* action, const StepOutcome& outcome) {
  RecordedEpisode& ep = episode_;
  ep.action.emplace_back(action, action + env.act_dim());
  ep.reward.push_back(outcome.reward);
  // every series keeps one value per step: zeros where a term was absent
  const RewardTerms& terms = env.last_terms();
  const size_t steps = ep.reward.size();
  for (int i = 0; i < terms.count(); ++i) {
    std::vector<double>& series = ep.terms[terms.name(i)];
    series.resize(steps - 1, 0.0);
    series.push_back(terms.value(i));
  }
  for (auto& [name, series] : ep.terms) series.resize(steps, 0.0);
  ep.terminated = outcome.terminated;
  PushState(env);
}

void EpisodeRecorder::PushState(const Env& env) {
  const mjData* d = env.data();
  episode_.qpos.emplace_back(d->qpos, d->qpos + episode_.nq);
  episode_.qvel.emplace_back(d->qvel, d->qvel + episode_.nv);
}

void TermTotals::OnStep(const Env& env, const double*, const StepOutcome&) {
  const RewardTerms& terms = env.last_terms();
  for (int i = 0; i < terms.count(); ++i) AddNamed(terms.name(i), terms.value(i), &sums_);
}

const double* EpisodeStepper::Begin(uint64_t seed) {
  env_.Seed(seed);
  const double* obs = env_.Reset();
  result_ = RolloutResult();
  if (sink_) sink_->OnReset(env_);
  return obs;
}

StepOutcome EpisodeStepper::Step(const double* action) {
  StepOutcome out = env_.Step(action);
  result_.ret += out.reward;
  ++result_.length;
  result_.terminated = out.terminated;
  result_.truncated = out.truncated;
  if (sink_) sink_->OnStep(env_, action, out);
  return out;
}

RolloutResult Rollout(Env& env, const ActionSource& policy, uint64_t seed, EpisodeSink* sink,
                      const RolloutLimits& limits) {
  EpisodeStepper stepper(env, sink);
  const double* obs = stepper.Begin(seed);
  std::vector<double> action(env.act_dim());
  while (true) {
    policy(obs, action.data());
    stepper.Step(action.data());
    if (stepper.done()) break;
    obs = env.observation();
    bool cancelled = limits.cancel && limits.cancel->load();
    if (cancelled || (limits.max_steps > 0 && stepper.result().length >= limits.max_steps)) {
      RolloutResult result = stepper.result();
      result.stopped = true;
      return result;
    }
  }
  return stepper.result();
}

}  // namespace aro
