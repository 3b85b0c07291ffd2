// The hand-written SAC gradients against LibTorch autograd on a transcription
// of SB3's SAC.train(): entropy loss, critic loss with the target from the
// current actor, actor loss with the updated critics, Adam, Polyak.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <random>
#include <string>
#include <vector>

#include "core/rl/sac_agent.h"

namespace aro {
namespace {

namespace F = torch::nn::functional;

torch::Tensor T(const float* p, std::vector<int64_t> sizes, bool grad = false) {
  return torch::from_blob(const_cast<float*>(p), sizes, torch::kFloat).clone().requires_grad_(grad);
}

struct Actor {
  torch::Tensor w1, b1, w2, b2, wh, bh;
  Actor(const float* p, const ActorLayout& l, bool grad) {
    int O = l.obs_dim, A = l.act_dim, H = l.hidden;
    w1 = T(p + l.w1, {H, O}, grad), b1 = T(p + l.b1, {H}, grad);
    w2 = T(p + l.w2, {H, H}, grad), b2 = T(p + l.b2, {H}, grad);
    wh = T(p + l.wh, {2 * A, H}, grad), bh = T(p + l.bh, {2 * A}, grad);
  }
  std::vector<torch::Tensor> params() { return {w1, b1, w2, b2, wh, bh}; }
  torch::Tensor head(const torch::Tensor& x) {
    auto h = torch::relu(F::linear(x, w1, b1));
    h = torch::relu(F::linear(h, w2, b2));
    return F::linear(h, wh, bh);
  }
};

struct Critics {
  std::vector<torch::Tensor> w1, b1, w2, b2, w3, b3;
  Critics(const float* p, const CriticLayout& l, bool grad) {
    int In = l.in, H = l.hidden;
    for (int i = 0; i < 2; ++i) {
      w1.push_back(T(p + l.w1 + i * H * In, {H, In}, grad));
      b1.push_back(T(p + l.b1 + i * H, {H}, grad));
      w2.push_back(T(p + l.w2 + i * H * H, {H, H}, grad));
      b2.push_back(T(p + l.b2 + i * H, {H}, grad));
      w3.push_back(T(p + l.w3 + i * H, {1, H}, grad));
      b3.push_back(T(p + l.b3 + i, {1}, grad));
    }
  }
  torch::Tensor q(int i, const torch::Tensor& x) {
    auto h = torch::relu(F::linear(x, w1[i], b1[i]));
    h = torch::relu(F::linear(h, w2[i], b2[i]));
    return F::linear(h, w3[i], b3[i]);
  }
  // flat gradient in CriticLayout order
  std::vector<float> flat_grad(const CriticLayout& l) {
    std::vector<float> out(l.size);
    auto put = [&](size_t off, const torch::Tensor& t) {
      auto g = t.grad().contiguous();
      std::copy(g.data_ptr<float>(), g.data_ptr<float>() + g.numel(), out.begin() + off);
    };
    int In = l.in, H = l.hidden;
    for (int i = 0; i < 2; ++i) {
      put(l.w1 + i * H * In, w1[i]), put(l.b1 + i * H, b1[i]);
      put(l.w2 + i * H * H, w2[i]), put(l.b2 + i * H, b2[i]);
      put(l.w3 + i * H, w3[i]), put(l.b3 + i, b3[i]);
    }
    return out;
  }
};

std::vector<float> FlatActorGrad(Actor& a, const ActorLayout& l) {
  std::vector<float> out(l.size);
  size_t offs[] = {l.w1, l.b1, l.w2, l.b2, l.wh, l.bh};
  auto ps = a.params();
  for (int k = 0; k < 6; ++k) {
    auto g = ps[k].grad().contiguous();
    std::copy(g.data_ptr<float>(), g.data_ptr<float>() + g.numel(), out.begin() + offs[k]);
  }
  return out;
}

void ExpectClose(const float* got, const std::vector<float>& want, double rtol, const char* what) {
  double scale = 0, err = 0;
  for (size_t i = 0; i < want.size(); ++i) {
    scale = std::max(scale, std::fabs(double(want[i])));
    err = std::max(err, std::fabs(double(got[i]) - want[i]));
  }
  EXPECT_GT(scale, 0) << what;
  EXPECT_LE(err, rtol * scale) << what << ": max error " << err << " of scale " << scale;
}

// One update of the agent (matmul = fp32 or bf16) against autograd in fp32;
// returns the agent's critic gradient. The tolerances are relative to the
// largest entry.
std::vector<float> CheckStepAgainstSb3(const std::string& matmul, double grad_rtol,
                                       double loss_rtol) {
  const int O = 5, A = 3, B = 16, H = 24;
  SacConfig c;
  c.matmul = matmul;
  c.batch_size = B;
  c.hidden_size = H;
  c.seed = 11;
  c.tau = 0.05;
  c.init_ent_coef = 0.3;
  SacAgent agent(c, O, A);
  const ActorLayout& al = agent.actor_layout();
  const CriticLayout& cl = agent.critic_layout();

  // a couple of warm-up steps so Adam has non-trivial moments
  std::mt19937_64 rng(2);
  std::normal_distribution<float> n;
  std::uniform_real_distribution<float> u(-1, 1);
  auto fill = [&] {
    for (int i = 0; i < B * O; ++i) agent.batch_obs()[i] = n(rng), agent.batch_next_obs()[i] = n(rng);
    for (int i = 0; i < B * A; ++i) agent.batch_action()[i] = u(rng);
    for (int i = 0; i < B; ++i) agent.batch_reward()[i] = n(rng), agent.batch_done()[i] = i % 5 == 0;
  };
  for (int i = 0; i < 3; ++i) fill(), agent.Update();
  fill();

  std::vector<float> actor0(agent.actor_params(), agent.actor_params() + al.size);
  std::vector<float> critic0(agent.critic_params(), agent.critic_params() + cl.size);
  std::vector<float> target0(agent.target_params(), agent.target_params() + cl.size);
  float log_alpha0 = static_cast<float>(agent.log_ent_coef());
  auto s = T(agent.batch_obs(), {B, O}), s_next = T(agent.batch_next_obs(), {B, O});
  auto act = T(agent.batch_action(), {B, A});
  auto rew = T(agent.batch_reward(), {B, 1}), done = T(agent.batch_done(), {B, 1});

  SacUpdateStats st = agent.Update();
  auto eps = T(agent.last_noise(), {2 * B, A});

  // SB3: actions_pi, log_prob = actor.action_log_prob(obs)
  Actor actor(actor0.data(), al, true);
  auto head = actor.head(torch::cat({s, s_next}, 0));
  auto mu = head.slice(1, 0, A);
  auto ls = torch::clamp(head.slice(1, A, 2 * A), -20, 2);
  auto sd = torch::exp(ls);
  auto pre = mu + sd * eps;
  auto a = torch::tanh(pre);
  auto logp = (-((pre - mu) * (pre - mu)) / (2 * sd * sd) - ls - std::log(std::sqrt(2 * M_PI)))
                  .sum(1) -
              torch::log(1 - a * a + 1e-6).sum(1);
  auto a_pi = a.slice(0, 0, B), logp_pi = logp.slice(0, 0, B).reshape({-1, 1});
  auto a_next = a.slice(0, B, 2 * B).detach(), logp_next = logp.slice(0, B, 2 * B).detach().reshape({-1, 1});

  // entropy coefficient loss
  auto log_alpha = torch::full({1}, log_alpha0, torch::requires_grad());
  double te = -A;
  auto ent_loss = -(log_alpha * (logp_pi + te).detach()).mean();
  ent_loss.backward();
  EXPECT_NEAR(agent.log_ent_coef_grad(), log_alpha.grad().item<float>(), 1e-4 + loss_rtol);
  EXPECT_NEAR(st.ent_coef_loss, ent_loss.item<float>(), 1e-4 + loss_rtol);
  auto alpha = torch::exp(log_alpha.detach());
  EXPECT_NEAR(st.ent_coef, alpha.item<float>(), 1e-6);

  // critic target from the current actor and the target critics
  torch::Tensor y;
  {
    torch::NoGradGuard ng;
    Critics tgt(target0.data(), cl, false);
    auto xn = torch::cat({s_next, a_next}, 1);
    auto qn = torch::min(tgt.q(0, xn), tgt.q(1, xn)) - alpha * logp_next;
    y = rew + (1 - done) * c.gamma * qn;
  }
  Critics critics(critic0.data(), cl, true);
  auto x = torch::cat({s, act}, 1);
  auto closs = 0.5 * (F::mse_loss(critics.q(0, x), y) + F::mse_loss(critics.q(1, x), y));
  closs.backward();
  EXPECT_NEAR(st.critic_loss, closs.item<float>(),
              loss_rtol * (1 + std::fabs(closs.item<float>())));
  ExpectClose(agent.critic_grad(), critics.flat_grad(cl), grad_rtol, "critic gradient");

  // actor loss with the updated critics (their weights take no gradient)
  Critics updated(agent.critic_params(), cl, false);
  auto xp = torch::cat({s, a_pi}, 1);
  auto qmin = torch::min(updated.q(0, xp), updated.q(1, xp));
  auto aloss = (alpha * logp_pi - qmin).mean();
  aloss.backward();
  EXPECT_NEAR(st.actor_loss, aloss.item<float>(),
              loss_rtol * (1 + std::fabs(aloss.item<float>())));
  ExpectClose(agent.actor_grad(), FlatActorGrad(actor, al), grad_rtol, "actor gradient");

  // Polyak with the updated critics
  std::vector<float> want(cl.size);
  for (size_t i = 0; i < cl.size; ++i)
    want[i] = (1 - c.tau) * target0[i] + c.tau * agent.critic_params()[i];
  ExpectClose(agent.target_params(), want, 1e-6, "target critics");
  return std::vector<float>(agent.critic_grad(), agent.critic_grad() + cl.size);
}

TEST(SacAutogradTest, HandWrittenStepMatchesSb3Transcription) {
  CheckStepAgainstSb3("fp32", 2e-4, 1e-4);
}

// bf16 products keep the gradients near the fp32 ones: each product rounds
// its inputs to 8 significant bits, and the actor's gradient passes through
// five of them, so a few percent of the largest entry (a wrong operand or
// layout gives errors of its whole size). They are really taken: the
// gradient differs from the fp32 agent's.
TEST(SacAutogradTest, Bf16ProductsStayCloseToTheFp32Step) {
  std::vector<float> fp32 = CheckStepAgainstSb3("fp32", 2e-4, 1e-4);
  std::vector<float> bf16 = CheckStepAgainstSb3("bf16", 1e-1, 2e-2);
  double diff = 0;
  for (size_t i = 0; i < fp32.size(); ++i) diff = std::max(diff, double(std::fabs(fp32[i] - bf16[i])));
  EXPECT_GT(diff, 1e-6) << "matmul=bf16 gave the fp32 gradient bit for bit";
}

// torch.optim.Adam from a fresh state against the agent's fused Adam
TEST(SacAutogradTest, FirstAdamStepMatchesTorchAdam) {
  const int O = 4, A = 2, B = 8, H = 16;
  SacConfig c;
  c.batch_size = B;
  c.hidden_size = H;
  SacAgent agent(c, O, A);
  const CriticLayout& cl = agent.critic_layout();
  std::mt19937_64 rng(4);
  std::normal_distribution<float> n;
  for (int i = 0; i < B * O; ++i) agent.batch_obs()[i] = n(rng), agent.batch_next_obs()[i] = n(rng);
  for (int i = 0; i < B * A; ++i) agent.batch_action()[i] = 0.5f * n(rng);
  for (int i = 0; i < B; ++i) agent.batch_reward()[i] = n(rng), agent.batch_done()[i] = 0;
  std::vector<float> critic0(agent.critic_params(), agent.critic_params() + cl.size);
  agent.Update();
  auto p = T(critic0.data(), {static_cast<int64_t>(cl.size)}, true);
  p.mutable_grad() = T(agent.critic_grad(), {static_cast<int64_t>(cl.size)});
  torch::optim::Adam opt({p}, torch::optim::AdamOptions(c.learning_rate));
  opt.step();
  std::vector<float> want(p.data_ptr<float>(), p.data_ptr<float>() + cl.size);
  ExpectClose(agent.critic_params(), want, 1e-6, "Adam step");
}

}  // namespace
}  // namespace aro
