// The one LibTorch translation unit of the SAC update. Only ATen's
// per-operator headers are included (not <torch/torch.h>), which keeps this
// file's compile time down.
#include "core/rl/sac_agent.h"

#include <ATen/Parallel.h>
#include <ATen/core/Tensor.h>
#include <ATen/ops/addmm.h>
#include <ATen/ops/baddbmm.h>
#include <ATen/ops/bmm.h>
#include <ATen/ops/empty.h>
#include <ATen/ops/from_blob.h>
#include <ATen/ops/mm.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/relu.h>
#include <ATen/ops/sum.h>
#include <ATen/ops/threshold_backward.h>
#include <c10/core/InferenceMode.h>

#include <dlfcn.h>
#include <immintrin.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <istream>
#include <ostream>
#include <sstream>
#include <string>

#include "core/common/binary_io.h"
#include "core/rl/bf16_matmul.h"

namespace aro {
namespace {

using at::Tensor;

constexpr uint32_t kAgentMagic = 0x41534131;  // "ASA1"
constexpr float kSquashEps = 1e-6f;           // SB3's epsilon in log(1 - a^2 + eps)

const std::vector<int64_t> kDim0{0}, kDim1{1};

Tensor Wrap(float* p, at::IntArrayRef sizes) {
  return at::from_blob(p, sizes, at::TensorOptions().dtype(at::kFloat));
}
Tensor Empty(at::IntArrayRef sizes) {
  return at::empty(sizes, at::TensorOptions().dtype(at::kFloat));
}

struct AdamState {
  std::vector<float> m, v;
  int64_t step = 0;
  void Resize(size_t n) { m.assign(n, 0.f), v.assign(n, 0.f); }
};

// torch.optim.Adam (amsgrad off, no weight decay), single-tensor variant,
// fused into one pass. With `target` set, SB3's polyak_update (target =
// target * (1 - tau) + tau * p) follows in the same pass on the freshly
// updated p, which is what a Polyak step after the actor step would see (the
// actor step leaves the critics alone). The AVX2 body is written with
// intrinsics because sqrt does not auto-vectorize under -fmath-errno; it does
// the same IEEE operations in the same order as the scalar one (no FMA), so
// both give the same bits.
struct AdamArgs {
  float b1, b2, c1, c2, neg_step_size, bc2_sqrt, eps, keep, tau;
};

inline void AdamScalar(float* __restrict p, const float* __restrict g, float* __restrict m,
                       float* __restrict v, size_t i, size_t n, const AdamArgs& a,
                       float* __restrict target) {
  for (; i < n; ++i) {
    float mi = m[i] * a.b1 + g[i] * a.c1;
    float vi = v[i] * a.b2 + a.c2 * (g[i] * g[i]);
    m[i] = mi;
    v[i] = vi;
    float denom = std::sqrt(vi) / a.bc2_sqrt + a.eps;
    float pi = p[i] + a.neg_step_size * (mi / denom);
    p[i] = pi;
    if (target != nullptr) target[i] = target[i] * a.keep + pi * a.tau;
  }
}

__attribute__((target("avx2"))) void AdamAvx2(float* __restrict p, const float* __restrict g,
                                              float* __restrict m, float* __restrict v,
                                              size_t n, const AdamArgs& a,
                                              float* __restrict target) {
  const __m256 b1 = _mm256_set1_ps(a.b1), b2 = _mm256_set1_ps(a.b2);
  const __m256 c1 = _mm256_set1_ps(a.c1), c2 = _mm256_set1_ps(a.c2);
  const __m256 nss = _mm256_set1_ps(a.neg_step_size), bc2s = _mm256_set1_ps(a.bc2_sqrt);
  const __m256 eps = _mm256_set1_ps(a.eps);
  const __m256 keep = _mm256_set1_ps(a.keep), tau = _mm256_set1_ps(a.tau);
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    __m256 gi = _mm256_loadu_ps(g + i);
    __m256 mi = _mm256_add_ps(_mm256_mul_ps(_mm256_loadu_ps(m + i), b1), _mm256_mul_ps(gi, c1));
    __m256 vi = _mm256_add_ps(_mm256_mul_ps(_mm256_loadu_ps(v + i), b2),
                              _mm256_mul_ps(c2, _mm256_mul_ps(gi, gi)));
    _mm256_storeu_ps(m + i, mi);
    _mm256_storeu_ps(v + i, vi);
    __m256 denom = _mm256_add_ps(_mm256_div_ps(_mm256_sqrt_ps(vi), bc2s), eps);
    __m256 pi = _mm256_add_ps(_mm256_loadu_ps(p + i), _mm256_mul_ps(nss, _mm256_div_ps(mi, denom)));
    _mm256_storeu_ps(p + i, pi);
    if (target != nullptr)
      _mm256_storeu_ps(target + i, _mm256_add_ps(_mm256_mul_ps(_mm256_loadu_ps(target + i), keep),
                                                 _mm256_mul_ps(pi, tau)));
  }
  AdamScalar(p, g, m, v, i, n, a, target);
}

void AdamKernel(float* p, const float* g, float* m, float* v, size_t n, const AdamArgs& a,
                float* target) {
  static const bool avx2 = __builtin_cpu_supports("avx2");
  if (avx2)
    AdamAvx2(p, g, m, v, n, a, target);
  else
    AdamScalar(p, g, m, v, 0, n, a, target);
}

// bias corrections are computed once per step, in double as torch does
void AdamStep(AdamState& s, float* p, const float* g, size_t n, const SacConfig& c,
              float* target = nullptr, float tau = 0) {
  ++s.step;
  double bc1 = 1.0 - std::pow(c.adam_beta1, static_cast<double>(s.step));
  double bc2 = 1.0 - std::pow(c.adam_beta2, static_cast<double>(s.step));
  AdamArgs a;
  a.b1 = static_cast<float>(c.adam_beta1);
  a.b2 = static_cast<float>(c.adam_beta2);
  a.c1 = 1.0f - a.b1;
  a.c2 = 1.0f - a.b2;
  a.neg_step_size = static_cast<float>(-c.learning_rate / bc1);
  a.bc2_sqrt = static_cast<float>(std::sqrt(bc2));
  a.eps = static_cast<float>(c.adam_eps);
  a.keep = 1.0f - tau;
  a.tau = tau;
  AdamKernel(p, g, s.m.data(), s.v.data(), n, a, target);
}

// ReLU backward and the bias gradient in one pass over a [rows, cols] block:
// d <- d where h > 0 else 0 (threshold_backward), bias_g[c] = sum_r d[r, c]
// (skipped when bias_g is null)
void ReluBackward(float* __restrict d, const float* __restrict h, int64_t rows, int64_t cols,
                  float* __restrict bias_g) {
  if (bias_g != nullptr) std::fill(bias_g, bias_g + cols, 0.f);
  for (int64_t r = 0; r < rows; ++r) {
    float* dr = d + r * cols;
    const float* hr = h + r * cols;
    if (bias_g != nullptr) {
      for (int64_t c = 0; c < cols; ++c) {
        float x = hr[c] > 0.f ? dr[c] : 0.f;
        dr[c] = x;
        bias_g[c] += x;
      }
    } else {
      for (int64_t c = 0; c < cols; ++c) dr[c] = hr[c] > 0.f ? dr[c] : 0.f;
    }
  }
}

void InitUniform(std::mt19937_64& rng, float* p, size_t n, int fan_in) {
  float bound = 1.0f / std::sqrt(static_cast<float>(fan_in));
  std::uniform_real_distribution<float> u(-bound, bound);
  for (size_t i = 0; i < n; ++i) p[i] = u(rng);
}

struct ActorViews {
  Tensor w1, b1, w2, b2, wh, bh;
  ActorViews() = default;
  ActorViews(float* base, const ActorLayout& l) {
    int O = l.obs_dim, A = l.act_dim, H = l.hidden;
    w1 = Wrap(base + l.w1, {H, O});
    b1 = Wrap(base + l.b1, {H});
    w2 = Wrap(base + l.w2, {H, H});
    b2 = Wrap(base + l.b2, {H});
    wh = Wrap(base + l.wh, {2 * A, H});
    bh = Wrap(base + l.bh, {2 * A});
  }
};

// biases shaped for broadcasting in baddbmm ([2,1,H]); grads flat ([2,H])
struct CriticViews {
  Tensor w1, b1, w2, b2, w3, b3;
  CriticViews() = default;
  CriticViews(float* base, const CriticLayout& l, bool as_grad) {
    int In = l.in, H = l.hidden;
    w1 = Wrap(base + l.w1, {2, H, In});
    w2 = Wrap(base + l.w2, {2, H, H});
    w3 = Wrap(base + l.w3, {2, 1, H});
    if (as_grad) {
      b1 = Wrap(base + l.b1, {2, H});
      b2 = Wrap(base + l.b2, {2, H});
      b3 = Wrap(base + l.b3, {2, 1});
    } else {
      b1 = Wrap(base + l.b1, {2, 1, H});
      b2 = Wrap(base + l.b2, {2, 1, H});
      b3 = Wrap(base + l.b3, {2, 1, 1});
    }
  }
};

MatView View(const Tensor& t) {
  MatView v;
  v.data = t.data_ptr<float>();
  const int64_t d = t.dim();
  v.rows = t.size(d - 2), v.cols = t.size(d - 1);
  v.row_stride = t.stride(d - 2), v.col_stride = t.stride(d - 1);
  if (d == 3 && t.stride(0) != 0) v.batch = t.size(0), v.batch_stride = t.stride(0);
  return v;
}

// out (densely packed) = a . b (+ bias: [cols] or [batch, 1, cols]) in bf16
void RunBf16(Bf16Matmul& bf16, Tensor& out, const Tensor& a, const Tensor& b,
             const Tensor* bias) {
  const int64_t d = out.dim();
  bf16.Run(View(a), View(b), out.data_ptr<float>(), d == 3 ? out.stride(0) : 0, out.stride(d - 2),
           bias != nullptr ? bias->data_ptr<float>() : nullptr,
           bias != nullptr && bias->dim() == 3 ? bias->stride(0) : 0);
}

// out = a . b, through bf16 when `bf16` is set, else ATen's fp32 GEMM (the
// same calls, so the fp32 path keeps its bits)
void Product(Tensor& out, const Tensor& a, const Tensor& b, Bf16Matmul* bf16) {
  if (bf16 != nullptr) {
    RunBf16(*bf16, out, a, b, nullptr);
  } else if (out.dim() == 3) {
    at::bmm_out(out, a, b);
  } else {
    at::mm_out(out, a, b);
  }
}

// out = bias + a . b; bias is [cols] for matrices or [batch, 1, cols]
void BiasProduct(Tensor& out, const Tensor& bias, const Tensor& a, const Tensor& b,
                 Bf16Matmul* bf16) {
  if (bf16 != nullptr) {
    RunBf16(*bf16, out, a, b, &bias);
  } else if (out.dim() == 3) {
    at::baddbmm_out(out, bias, a, b);
  } else {
    at::addmm_out(out, bias, a, b);
  }
}

// The output layers (2 * act_dim and 1 wide) stay fp32: they are a small
// share of the work, and the Q values and the policy's mean and log std keep
// full precision.
void ActorForward(const ActorViews& p, const Tensor& x, Tensor& h1, Tensor& h2, Tensor& head,
                  Bf16Matmul* bf16 = nullptr) {
  BiasProduct(h1, p.b1, x, p.w1.t(), bf16);
  at::relu_(h1);
  BiasProduct(h2, p.b2, h1, p.w2.t(), bf16);
  at::relu_(h2);
  at::addmm_out(head, p.bh, h2, p.wh.t());
}

// both critics at once on the same input x [B, In]
void CriticForward(const CriticViews& p, const Tensor& x, Tensor& h1, Tensor& h2, Tensor& q,
                   Bf16Matmul* bf16) {
  Tensor x2 = x.unsqueeze(0).expand({2, x.size(0), x.size(1)});
  BiasProduct(h1, p.b1, x2, p.w1.transpose(1, 2), bf16);
  at::relu_(h1);
  BiasProduct(h2, p.b2, h1, p.w2.transpose(1, 2), bf16);
  at::relu_(h2);
  at::baddbmm_out(q, p.b3, h2, p.w3.transpose(1, 2));
}

}  // namespace

ActorLayout::ActorLayout(int o, int a, int h) : obs_dim(o), act_dim(a), hidden(h) {
  size_t n = 0;
  w1 = n, n += static_cast<size_t>(h) * o;
  b1 = n, n += h;
  w2 = n, n += static_cast<size_t>(h) * h;
  b2 = n, n += h;
  wh = n, n += static_cast<size_t>(2 * a) * h;
  bh = n, n += 2 * a;
  size = n;
}

CriticLayout::CriticLayout(int o, int a, int h) : in(o + a), hidden(h) {
  size_t n = 0;
  w1 = n, n += 2ull * h * in;
  b1 = n, n += 2ull * h;
  w2 = n, n += 2ull * h * h;
  b2 = n, n += 2ull * h;
  w3 = n, n += 2ull * h;
  b3 = n, n += 2;
  size = n;
}

void SetTorchThreads(int threads) {
  threads = std::max(1, threads);
  at::set_num_threads(threads);
  // LibTorch does not size OpenBLAS's own pool; it is loaded with LibTorch,
  // so look it up at run time instead of linking it
  using SetThreads = void (*)(int);
  if (auto fn = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads")))
    fn(threads);
}

// ---------------------------------------------------------------------------
// ActorRunner

struct ActorRunner::Impl {
  int O, A;
  float ls_min, ls_max;
  ActorViews p;
  Tensor x, h1, h2, head;
};

ActorRunner::ActorRunner(int obs_dim, int act_dim, int hidden, const float* params,
                         double log_std_min, double log_std_max)
    : impl_(std::make_unique<Impl>()) {
  c10::InferenceMode guard;
  ActorLayout l(obs_dim, act_dim, hidden);
  impl_->O = obs_dim;
  impl_->A = act_dim;
  impl_->ls_min = static_cast<float>(log_std_min);
  impl_->ls_max = static_cast<float>(log_std_max);
  impl_->p = ActorViews(const_cast<float*>(params), l);
  impl_->x = Empty({1, obs_dim});
  impl_->h1 = Empty({1, hidden});
  impl_->h2 = Empty({1, hidden});
  impl_->head = Empty({1, 2 * act_dim});
}

ActorRunner::~ActorRunner() = default;

void ActorRunner::Act(const double* obs, bool deterministic, std::mt19937_64* rng,
                      float* action) {
  c10::InferenceMode guard;
  Impl& m = *impl_;
  float* x = m.x.data_ptr<float>();
  for (int i = 0; i < m.O; ++i) x[i] = static_cast<float>(obs[i]);
  ActorForward(m.p, m.x, m.h1, m.h2, m.head);
  const float* hd = m.head.data_ptr<float>();
  if (deterministic) {
    for (int j = 0; j < m.A; ++j) action[j] = std::tanh(hd[j]);
    return;
  }
  std::normal_distribution<float> normal(0.f, 1.f);
  for (int j = 0; j < m.A; ++j) {
    float ls = std::clamp(hd[m.A + j], m.ls_min, m.ls_max);
    action[j] = std::tanh(hd[j] + std::exp(ls) * normal(*rng));
  }
}

// ---------------------------------------------------------------------------
// SacAgent

struct SacAgent::Impl {
  SacConfig cfg;
  int O, A, H, B, In;
  ActorLayout al;
  CriticLayout cl;
  std::vector<float> actor, critic, target, actor_g, critic_g;
  AdamState actor_opt, critic_opt, alpha_opt;
  std::vector<float> log_alpha{0.f}, log_alpha_g{0.f};
  float target_entropy;
  std::mt19937_64 rng;
  int64_t updates = 0;

  ActorViews ap, ag;
  CriticViews cp, tp, cg;
  // batch: s rows then s' rows, so one actor pass serves both
  Tensor s2, act, rew, done, eps;
  // actor pass on 2B rows; squashed actions, log-probs, std
  Tensor ah1, ah2, ahead;
  std::vector<float> api, logp, stdv;
  // critic passes (shared by the target, online and actor-step passes)
  Tensor x, h1, h2, q, tq, dq, dh2, dh1, dxa;
  std::vector<float> dx_sel;
  std::vector<int> sel_rows;
  std::vector<int8_t> row_owner;  // the critic whose Q the min took, per row
  std::vector<float> y;
  // actor backward
  Tensor dhead, dah2, dah1;
  std::unique_ptr<ActorRunner> runner;
  // set when the update's large products run in bf16 (SacConfig::matmul)
  std::unique_ptr<Bf16Matmul> bf16;

  Impl(const SacConfig& c, int o, int a)
      : cfg(c), O(o), A(a), H(c.hidden_size), B(c.batch_size), In(o + a), al(o, a, H),
        cl(o, a, H) {}

  void Build() {
    c10::InferenceMode guard;
    actor.assign(al.size, 0.f);
    actor_g.assign(al.size, 0.f);
    critic.assign(cl.size, 0.f);
    critic_g.assign(cl.size, 0.f);
    target.assign(cl.size, 0.f);
    actor_opt.Resize(al.size);
    critic_opt.Resize(cl.size);
    alpha_opt.Resize(1);
    ap = ActorViews(actor.data(), al);
    ag = ActorViews(actor_g.data(), al);
    cp = CriticViews(critic.data(), cl, false);
    tp = CriticViews(target.data(), cl, false);
    cg = CriticViews(critic_g.data(), cl, true);
    s2 = Empty({2 * B, O});
    act = Empty({B, A});
    rew = Empty({B});
    done = Empty({B});
    eps = Empty({2 * B, A});
    ah1 = Empty({2 * B, H});
    ah2 = Empty({2 * B, H});
    ahead = Empty({2 * B, 2 * A});
    api.assign(2 * B * A, 0.f);
    logp.assign(2 * B, 0.f);
    stdv.assign(2 * B * A, 0.f);
    x = Empty({B, In});
    h1 = Empty({2, B, H});
    h2 = Empty({2, B, H});
    q = Empty({2, B, 1});
    tq = Empty({2, B, 1});
    dq = Empty({2, B, 1});
    dh2 = Empty({2, B, H});
    dh1 = Empty({2, B, H});
    dxa = Empty({2, B, A});
    dx_sel.assign(static_cast<size_t>(B) * A, 0.f);
    sel_rows.assign(B, 0);
    row_owner.assign(B, 0);
    y.assign(B, 0.f);
    dhead = Empty({B, 2 * A});
    dah2 = Empty({B, H});
    dah1 = Empty({B, H});
    runner = std::make_unique<ActorRunner>(O, A, H, actor.data(), cfg.log_std_min,
                                           cfg.log_std_max);
  }

  void Init() {
    rng.seed(cfg.seed);
    // PyTorch's nn.Linear default: U(+-1/sqrt(fan_in)) for weights and biases
    InitUniform(rng, &actor[al.w1], al.b1 - al.w1, O);
    InitUniform(rng, &actor[al.b1], H, O);
    InitUniform(rng, &actor[al.w2], al.b2 - al.w2, H);
    InitUniform(rng, &actor[al.b2], H, H);
    InitUniform(rng, &actor[al.wh], al.bh - al.wh, H);
    InitUniform(rng, &actor[al.bh], 2 * A, H);
    for (int i = 0; i < 2; ++i) {
      InitUniform(rng, &critic[cl.w1 + i * H * In], H * In, In);
      InitUniform(rng, &critic[cl.b1 + i * H], H, In);
      InitUniform(rng, &critic[cl.w2 + i * H * H], H * H, H);
      InitUniform(rng, &critic[cl.b2 + i * H], H, H);
      InitUniform(rng, &critic[cl.w3 + i * H], H, H);
      InitUniform(rng, &critic[cl.b3 + i], 1, H);
    }
    target = critic;
    log_alpha[0] = static_cast<float>(std::log(cfg.init_ent_coef));
    target_entropy = static_cast<float>(cfg.EffectiveTargetEntropy(A));
  }

  // fills x with [obs rows of s2 starting at `row`, actions]
  void FillCriticInput(int row, const float* actions) {
    float* xp = x.data_ptr<float>();
    const float* sp = s2.data_ptr<float>() + static_cast<size_t>(row) * O;
    for (int b = 0; b < B; ++b) {
      std::memcpy(xp + b * In, sp + b * O, sizeof(float) * O);
      std::memcpy(xp + b * In + O, actions + b * A, sizeof(float) * A);
    }
  }

  // per critic: d [2, B, H] against h, bias gradient into bias_g [2, H]
  void ReluBackwardBoth(Tensor& d, const Tensor& h, Tensor& bias_g) {
    const int64_t n = static_cast<int64_t>(B) * H;
    for (int i = 0; i < 2; ++i)
      ReluBackward(d.data_ptr<float>() + i * n, h.data_ptr<float>() + i * n, B, H,
                   bias_g.data_ptr<float>() + i * H);
  }

  void CriticBackwardFull() {
    Tensor x2 = x.unsqueeze(0).expand({2, B, In});
    at::bmm_out(cg.w3, dq.transpose(1, 2), h2);
    at::sum_out(cg.b3, dq, kDim1);
    at::bmm_out(dh2, dq, cp.w3);
    ReluBackwardBoth(dh2, h2, cg.b2);
    Product(cg.w2, dh2.transpose(1, 2), h1, bf16.get());
    Product(dh1, dh2, cp.w2, bf16.get());
    ReluBackwardBoth(dh1, h1, cg.b1);
    Product(cg.w1, dh1.transpose(1, 2), x2, bf16.get());
  }

  // d(-mean_b min_i Q_i(s_b, a_b))/d(action) only, no weight gradients. The
  // min passes the gradient to one critic per row (the first on ties, as
  // torch.min's index does), so the other critic's rows are exactly zero:
  // only the selected rows go through each critic (sel_rows: critic 0's
  // rows, then critic 1's from n0 on), half the products of a dense pass.
  // Writes d/da into dx_sel [B, A].
  void CriticBackwardToAction(int n0, float scale) {
    if (bf16 != nullptr) return CriticBackwardToActionDense(n0, scale);
    const float* h2p = h2.data_ptr<float>();
    const float* h1p = h1.data_ptr<float>();
    const float* w3 = critic.data() + cl.w3;
    float* d2 = dh2.data_ptr<float>();
    float* d1 = dh1.data_ptr<float>();
    const int64_t Hs = H;
    for (int r = 0; r < B; ++r) {
      const int i = r < n0 ? 0 : 1;
      const float* hr = h2p + (static_cast<int64_t>(i) * B + sel_rows[r]) * Hs;
      const float* w = w3 + i * Hs;
      float* dr = d2 + r * Hs;
      for (int64_t k = 0; k < Hs; ++k) dr[k] = hr[k] > 0.f ? scale * w[k] : 0.f;
    }
    Tensor cd2 = dh2.view({2 * B, H}), cd1 = dh1.view({2 * B, H});
    Tensor cdx = dxa.view({2 * B, A});
    for (int i = 0; i < 2; ++i) {
      const int off = i == 0 ? 0 : n0, n = i == 0 ? n0 : B - n0;
      if (n == 0) continue;
      Tensor out = cd1.narrow(0, off, n);
      at::mm_out(out, cd2.narrow(0, off, n), cp.w2.select(0, i));
    }
    for (int r = 0; r < B; ++r) {
      const int i = r < n0 ? 0 : 1;
      const float* hr = h1p + (static_cast<int64_t>(i) * B + sel_rows[r]) * Hs;
      float* dr = d1 + r * Hs;
      for (int64_t k = 0; k < Hs; ++k) dr[k] = hr[k] > 0.f ? dr[k] : 0.f;
    }
    for (int i = 0; i < 2; ++i) {
      const int off = i == 0 ? 0 : n0, n = i == 0 ? n0 : B - n0;
      if (n == 0) continue;
      Tensor out = cdx.narrow(0, off, n);
      at::mm_out(out, cd1.narrow(0, off, n), cp.w1.select(0, i).narrow(1, O, A));
    }
    const float* dxp = dxa.data_ptr<float>();
    for (int r = 0; r < B; ++r)
      std::memcpy(&dx_sel[static_cast<size_t>(sel_rows[r]) * A], dxp + r * A, sizeof(float) * A);
  }

  // The same gradient with both critics on all B rows (a row the min did not
  // pick from a critic is zero there), so the products keep one shape and
  // oneDNN one primitive each: twice the products of the sparse pass, at
  // bf16 speed.
  void CriticBackwardToActionDense(int n0, float scale) {
    std::vector<int8_t>& owner = row_owner;
    for (int r = 0; r < B; ++r) owner[sel_rows[r]] = r < n0 ? 0 : 1;
    const float* h2p = h2.data_ptr<float>();
    const float* h1p = h1.data_ptr<float>();
    const float* w3 = critic.data() + cl.w3;
    float* d2 = dh2.data_ptr<float>();
    float* d1 = dh1.data_ptr<float>();
    const int64_t Hs = H;
    for (int i = 0; i < 2; ++i)
      for (int b = 0; b < B; ++b) {
        const int64_t row = (static_cast<int64_t>(i) * B + b) * Hs;
        if (owner[b] != i) {
          std::fill(d2 + row, d2 + row + Hs, 0.f);
          continue;
        }
        for (int64_t k = 0; k < Hs; ++k) d2[row + k] = h2p[row + k] > 0.f ? scale * w3[i * Hs + k] : 0.f;
      }
    Product(dh1, dh2, cp.w2, bf16.get());
    for (int64_t k = 0; k < 2 * B * Hs; ++k) d1[k] = h1p[k] > 0.f ? d1[k] : 0.f;
    Product(dxa, dh1, cp.w1.narrow(2, O, A), bf16.get());
    const float* dxp = dxa.data_ptr<float>();
    for (int b = 0; b < B; ++b)
      std::memcpy(&dx_sel[static_cast<size_t>(b) * A], dxp + (owner[b] * B + b) * A,
                  sizeof(float) * A);
  }

  void ActorBackward() {
    Tensor h2s = ah2.narrow(0, 0, B), h1s = ah1.narrow(0, 0, B), ss = s2.narrow(0, 0, B);
    Product(ag.wh, dhead.t(), h2s, bf16.get());
    at::sum_out(ag.bh, dhead, kDim0);
    at::mm_out(dah2, dhead, ap.wh);
    ReluBackward(dah2.data_ptr<float>(), h2s.data_ptr<float>(), B, H, ag.b2.data_ptr<float>());
    Product(ag.w2, dah2.t(), h1s, bf16.get());
    Product(dah1, dah2, ap.w2, bf16.get());
    ReluBackward(dah1.data_ptr<float>(), h1s.data_ptr<float>(), B, H, ag.b1.data_ptr<float>());
    Product(ag.w1, dah1.t(), ss, bf16.get());
  }

  // the mean over the batch as a factor
  float InvBatch() const { return 1.0f / static_cast<float>(B); }

  // 1. actor on s and s' in one pass: a = tanh(mu + std * eps), log pi, with
  // fresh noise; returns the mean log pi over the s rows
  double SamplePolicy() {
    const int B2 = 2 * B;
    const float ls_min = static_cast<float>(cfg.log_std_min);
    const float ls_max = static_cast<float>(cfg.log_std_max);
    float* e = eps.data_ptr<float>();
    {
      std::normal_distribution<float> normal(0.f, 1.f);
      for (int i = 0; i < B2 * A; ++i) e[i] = normal(rng);
    }
    ActorForward(ap, s2, ah1, ah2, ahead, bf16.get());
    const float* hd = ahead.data_ptr<float>();
    for (int r = 0; r < B2; ++r) {
      float lp = 0;
      for (int j = 0; j < A; ++j) {
        float ls = std::clamp(hd[r * 2 * A + A + j], ls_min, ls_max);
        lp += SquashedGaussianSample(hd[r * 2 * A + j], ls, e[r * A + j], &api[r * A + j],
                                     &stdv[r * A + j]);
      }
      logp[r] = lp;
    }
    double mean_logp = 0;
    for (int b = 0; b < B; ++b) mean_logp += logp[b];
    mean_logp /= B;
    return mean_logp;
  }

  // 2. entropy coefficient: returns alpha for this step, taken before its
  // update
  float UpdateEntCoef(double mean_logp, SacUpdateStats* st) {
    const float alpha = std::exp(log_alpha[0]);
    st->ent_coef = alpha;
    if (cfg.auto_ent_coef) {
      float g = -static_cast<float>(mean_logp + target_entropy);
      st->ent_coef_loss = log_alpha[0] * g;
      log_alpha_g[0] = g;
      AdamStep(alpha_opt, log_alpha.data(), log_alpha_g.data(), 1, cfg);
    }
    return alpha;
  }

  // 3. target: y = r + (1 - done) * gamma * (min_i Q'_i(s', a') - alpha * log pi')
  void ComputeTargets(float alpha) {
    FillCriticInput(B, api.data() + B * A);
    CriticForward(tp, x, h1, h2, tq, bf16.get());
    const float* tqp = tq.data_ptr<float>();
    const float* rp = rew.data_ptr<float>();
    const float* dp = done.data_ptr<float>();
    const float gamma = static_cast<float>(cfg.gamma);
    for (int b = 0; b < B; ++b) {
      float next_q = std::min(tqp[b], tqp[B + b]) - alpha * logp[B + b];
      y[b] = rp[b] + (1.0f - dp[b]) * gamma * next_q;
    }
  }

  // 4. critics: 0.5 * sum_i mean_b (Q_i - y)^2; returns the loss
  double UpdateCritics() {
    const float inv_b = InvBatch();
    FillCriticInput(0, act.data_ptr<float>());
    CriticForward(cp, x, h1, h2, q, bf16.get());
    const float* qp = q.data_ptr<float>();
    float* dqp = dq.data_ptr<float>();
    double closs = 0;
    for (int i = 0; i < 2; ++i)
      for (int b = 0; b < B; ++b) {
        float d = qp[i * B + b] - y[b];
        closs += static_cast<double>(d) * d;
        dqp[i * B + b] = d * inv_b;
      }
    CriticBackwardFull();
    // 6. (fused) Polyak update of the targets from the just-updated critics
    const bool polyak = updates % cfg.target_update_interval == 0;
    AdamStep(critic_opt, critic.data(), critic_g.data(), critic.size(), cfg,
             polyak ? target.data() : nullptr, static_cast<float>(cfg.tau));
    return 0.5 * closs / B;
  }

  // 5. actor: mean(alpha * log pi - min_i Q_i(s, a_pi)) with the new critics;
  // returns the loss
  double UpdateActor(float alpha) {
    {
      float* xp = x.data_ptr<float>();
      for (int b = 0; b < B; ++b)
        std::memcpy(xp + b * In + O, api.data() + b * A, sizeof(float) * A);
    }
    CriticForward(cp, x, h1, h2, q, bf16.get());
    const float* qp = q.data_ptr<float>();
    double aloss = 0;
    int n0 = 0, n1 = 0;
    for (int b = 0; b < B; ++b) {
      float q0 = qp[b], q1 = qp[B + b];
      bool second = q1 < q0;
      aloss += alpha * logp[b] - (second ? q1 : q0);
      if (second)
        sel_rows[B - 1 - n1++] = b;
      else
        sel_rows[n0++] = b;
    }
    CriticBackwardToAction(n0, -InvBatch());
    ActorHeadGradient(alpha);
    ActorBackward();
    AdamStep(actor_opt, actor.data(), actor_g.data(), actor.size(), cfg);
    return aloss / B;
  }

  // d(actor loss)/d(mu, log std) into dhead, from d/da in dx_sel
  void ActorHeadGradient(float alpha) {
    const float ls_min = static_cast<float>(cfg.log_std_min);
    const float ls_max = static_cast<float>(cfg.log_std_max);
    const float* e = eps.data_ptr<float>();
    const float* dxp = dx_sel.data();
    const float* raw = ahead.data_ptr<float>();
    float* dh = dhead.data_ptr<float>();
    const float alpha_b = alpha * InvBatch();
    for (int b = 0; b < B; ++b)
      for (int j = 0; j < A; ++j) {
        float a = api[b * A + j];
        float one_m_a2 = 1.0f - a * a;
        float da = alpha_b * 2.0f * a / (one_m_a2 + kSquashEps) + dxp[b * A + j];
        float du = da * one_m_a2;
        // the Gaussian term's gradient is -1 per log std (the (u - mu)^2 part
        // cancels under the reparameterization)
        float dls = du * e[b * A + j] * stdv[b * A + j] - alpha_b;
        float lr = raw[b * 2 * A + A + j];
        dh[b * 2 * A + j] = du;
        dh[b * 2 * A + A + j] = (lr >= ls_min && lr <= ls_max) ? dls : 0.f;
      }
  }

  SacUpdateStats Update() {
    c10::InferenceMode guard;
    SacUpdateStats st;
    const double mean_logp = SamplePolicy();
    st.entropy = -mean_logp;
    const float alpha = UpdateEntCoef(mean_logp, &st);
    ComputeTargets(alpha);
    st.critic_loss = UpdateCritics();
    st.actor_loss = UpdateActor(alpha);
    ++updates;
    return st;
  }

  SacUpdateStats UpdateCriticsOnly() {
    c10::InferenceMode guard;
    SacUpdateStats st;
    // the policy's next actions for the targets; its own step is skipped
    st.entropy = -SamplePolicy();
    const float alpha = std::exp(log_alpha[0]);
    st.ent_coef = alpha;
    ComputeTargets(alpha);
    st.critic_loss = UpdateCritics();
    return st;
  }
};

SacAgent::SacAgent(const SacConfig& config, int obs_dim, int act_dim)
    : impl_(std::make_unique<Impl>(config, obs_dim, act_dim)) {
  SetTorchThreads(config.threads);
  if (config.UsesBf16Matmul()) impl_->bf16 = std::make_unique<Bf16Matmul>();
  impl_->Build();
  impl_->Init();
}

SacAgent::~SacAgent() = default;
SacAgent::SacAgent(SacAgent&&) noexcept = default;
SacAgent& SacAgent::operator=(SacAgent&&) noexcept = default;

int SacAgent::obs_dim() const { return impl_->O; }
int SacAgent::act_dim() const { return impl_->A; }
int SacAgent::batch_size() const { return impl_->B; }
float* SacAgent::batch_obs() { return impl_->s2.data_ptr<float>(); }
float* SacAgent::batch_next_obs() {
  return impl_->s2.data_ptr<float>() + static_cast<size_t>(impl_->B) * impl_->O;
}
float* SacAgent::batch_action() { return impl_->act.data_ptr<float>(); }
float* SacAgent::batch_reward() { return impl_->rew.data_ptr<float>(); }
float* SacAgent::batch_done() { return impl_->done.data_ptr<float>(); }
SacUpdateStats SacAgent::Update() { return impl_->Update(); }
SacUpdateStats SacAgent::UpdateCritics() { return impl_->UpdateCriticsOnly(); }
void SacAgent::Act(const double* obs, bool deterministic, float* action) {
  impl_->runner->Act(obs, deterministic, &impl_->rng, action);
}
double SacAgent::log_ent_coef() const { return impl_->log_alpha[0]; }
int64_t SacAgent::num_updates() const { return impl_->updates; }
const SacConfig& SacAgent::config() const { return impl_->cfg; }
void SacAgent::set_learning_rate(double learning_rate) { impl_->cfg.learning_rate = learning_rate; }
float* SacAgent::actor_params() { return impl_->actor.data(); }
float* SacAgent::critic_params() { return impl_->critic.data(); }
float* SacAgent::target_params() { return impl_->target.data(); }
const float* SacAgent::actor_grad() const { return impl_->actor_g.data(); }
const float* SacAgent::critic_grad() const { return impl_->critic_g.data(); }
double SacAgent::log_ent_coef_grad() const { return impl_->log_alpha_g[0]; }
const float* SacAgent::last_noise() const { return impl_->eps.data_ptr<float>(); }
const ActorLayout& SacAgent::actor_layout() const { return impl_->al; }
const CriticLayout& SacAgent::critic_layout() const { return impl_->cl; }

void SacAgent::Save(std::ostream& out) const {
  const Impl& m = *impl_;
  Put(out, kAgentMagic);
  Put(out, static_cast<int32_t>(m.O));
  Put(out, static_cast<int32_t>(m.A));
  Put(out, static_cast<int32_t>(m.H));
  PutVector(out, m.actor);
  PutVector(out, m.critic);
  PutVector(out, m.target);
  for (const AdamState* s : {&m.actor_opt, &m.critic_opt, &m.alpha_opt}) {
    PutVector(out, s->m);
    PutVector(out, s->v);
    Put(out, s->step);
  }
  PutVector(out, m.log_alpha);
  Put(out, m.updates);
  std::ostringstream rng;
  rng << m.rng;
  PutString(out, rng.str());
}

Status SacAgent::Load(std::istream& in) {
  Impl& m = *impl_;
  uint32_t magic = 0;
  int32_t o = 0, a = 0, h = 0;
  if (!Get(in, &magic) || magic != kAgentMagic) return MakeError("not an aro SAC agent file");
  if (!Get(in, &o) || !Get(in, &a) || !Get(in, &h)) return MakeError("agent file is truncated");
  if (o != m.O || a != m.A || h != m.H)
    return MakeError("agent file is for obs " + std::to_string(o) + ", act " +
                     std::to_string(a) + ", hidden " + std::to_string(h) +
                     "; this agent has " + std::to_string(m.O) + ", " + std::to_string(m.A) +
                     ", " + std::to_string(m.H));
  bool ok = GetVector(in, &m.actor) && GetVector(in, &m.critic) && GetVector(in, &m.target);
  for (AdamState* s : {&m.actor_opt, &m.critic_opt, &m.alpha_opt})
    ok = ok && GetVector(in, &s->m) && GetVector(in, &s->v) && Get(in, &s->step);
  ok = ok && GetVector(in, &m.log_alpha) && Get(in, &m.updates);
  std::string rng;
  ok = ok && GetString(in, &rng);
  if (!ok) return MakeError("agent file is truncated or malformed");
  std::istringstream rs(rng);
  rs >> m.rng;
  if (!rs) return MakeError("agent file has a malformed generator state");
  return Status::Ok();
}

double GemmBoundUpdatesPerSecond(const SacConfig& config, int obs_dim, int act_dim,
                                 double seconds) {
  SetTorchThreads(config.threads);
  c10::InferenceMode guard;
  const int64_t B = config.batch_size, H = config.hidden_size, O = obs_dim, A = act_dim;
  const int64_t In = O + A;
  auto R = [](at::IntArrayRef s) { return at::rand(s, at::TensorOptions().dtype(at::kFloat)); };
  // actor
  Tensor s2 = R({2 * B, O}), aw1 = R({H, O}), aw2 = R({H, H}), awh = R({2 * A, H});
  Tensor ah1 = R({2 * B, H}), ah2 = R({2 * B, H}), ahead = R({2 * B, 2 * A});
  Tensor dhead = R({B, 2 * A}), dah = R({B, H}), gw1 = R({H, O}), gw2 = R({H, H}),
         gwh = R({2 * A, H}), dah1 = R({B, H});
  // critics
  Tensor x2 = R({2, B, In}), cw1 = R({2, H, In}), cw2 = R({2, H, H}), cw3 = R({2, 1, H});
  Tensor h1 = R({2, B, H}), h2 = R({2, B, H}), q = R({2, B, 1}), dq = R({2, B, 1});
  Tensor dh = R({2, B, H}), gcw1 = R({2, H, In}), gcw2 = R({2, H, H}), gcw3 = R({2, 1, H}),
         dxa = R({2, B, A});
  auto one = [&] {
    at::mm_out(ah1, s2, aw1.t());
    at::mm_out(ah2, ah1, aw2.t());
    at::mm_out(ahead, ah2, awh.t());
    for (int pass = 0; pass < 3; ++pass) {  // target, online, actor-step forwards
      at::bmm_out(h1, x2, cw1.transpose(1, 2));
      at::bmm_out(h2, h1, cw2.transpose(1, 2));
      at::bmm_out(q, h2, cw3.transpose(1, 2));
    }
    at::bmm_out(gcw3, dq.transpose(1, 2), h2);  // critic backward
    at::bmm_out(dh, dq, cw3);
    at::bmm_out(gcw2, dh.transpose(1, 2), h1);
    at::bmm_out(h1, dh, cw2);
    at::bmm_out(gcw1, h1.transpose(1, 2), x2);
    at::bmm_out(dh, dq, cw3);  // actor step, to the action only
    at::bmm_out(h1, dh, cw2);
    at::bmm_out(dxa, h1, cw1.narrow(2, O, A));
    Tensor h2s = ah2.narrow(0, 0, B), h1s = ah1.narrow(0, 0, B);  // actor backward
    at::mm_out(gwh, dhead.t(), h2s);
    at::mm_out(dah, dhead, awh);
    at::mm_out(gw2, dah.t(), h1s);
    at::mm_out(dah1, dah, aw2);
    at::mm_out(gw1, dah1.t(), s2.narrow(0, 0, B));
  };
  for (int i = 0; i < 5; ++i) one();
  auto t0 = std::chrono::steady_clock::now();
  int64_t n = 0;
  double elapsed = 0;
  do {
    for (int i = 0; i < 10; ++i) one();
    n += 10;
    elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  } while (elapsed < seconds);
  return n / elapsed;
}

double FlopsPerUpdate(const SacConfig& config, int obs_dim, int act_dim) {
  const double B = config.batch_size, H = config.hidden_size, O = obs_dim, A = act_dim;
  const double In = O + A;
  double actor_fwd = 2 * B * (O * H + H * H + H * 2 * A);         // on s and s'
  double critic_fwd = 2 * B * (In * H + H * H + H);                // both critics
  double critic_bwd = 2 * B * (H + H + H * H + H * H + H * In);    // both critics
  double to_action = 2 * B * (H + H * H + H * A);                  // both critics
  double actor_bwd = B * (2 * A * H * 2 + H * H * 2 + H * O);
  return 2 * (actor_fwd + 3 * critic_fwd + critic_bwd + to_action + actor_bwd);
}

double MatmulGflops(int n, double seconds) {
  c10::InferenceMode guard;
  auto opts = at::TensorOptions().dtype(at::kFloat);
  Tensor a = at::rand({n, n}, opts), b = at::rand({n, n}, opts), c = at::empty({n, n}, opts);
  for (int i = 0; i < 5; ++i) at::mm_out(c, a, b);
  auto t0 = std::chrono::steady_clock::now();
  int64_t k = 0;
  double elapsed = 0;
  do {
    for (int i = 0; i < 20; ++i) at::mm_out(c, a, b);
    k += 20;
    elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  } while (elapsed < seconds);
  return 2.0 * n * n * n * k / elapsed / 1e9;
}

}  // namespace aro
