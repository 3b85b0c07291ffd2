#include "core/rl/bf16_matmul.h"

#include <immintrin.h>

#include <cstring>
#include <string>
#include <oneapi/dnnl/dnnl.hpp>

namespace aro {
namespace {

using dnnl::memory;

uint16_t RoundToBf16(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof(u));
  if ((u & 0x7fffffffu) > 0x7f800000u) return static_cast<uint16_t>((u >> 16) | 0x40);  // NaN
  u += 0x7fffu + ((u >> 16) & 1u);  // round to nearest, ties to even
  return static_cast<uint16_t>(u >> 16);
}

// the same rounding as RoundToBf16 (vcvtne2ps2bf16 rounds to nearest even)
__attribute__((target("avx512f,avx512bf16,avx512bw,avx512vl"))) void ToBf16Avx512(
    const float* src, uint16_t* dst, size_t n) {
  size_t i = 0;
  for (; i + 32 <= n; i += 32) {
    __m512bh v = _mm512_cvtne2ps_pbh(_mm512_loadu_ps(src + i + 16), _mm512_loadu_ps(src + i));
    _mm512_storeu_si512(dst + i, reinterpret_cast<__m512i>(v));
  }
  for (; i < n; ++i) dst[i] = RoundToBf16(src[i]);
}

void ToBf16(const float* src, uint16_t* dst, size_t n) {
  static const bool fast = __builtin_cpu_supports("avx512bf16");
  if (fast) {
    ToBf16Avx512(src, dst, n);
    return;
  }
  for (size_t i = 0; i < n; ++i) dst[i] = RoundToBf16(src[i]);
}

// elements from the first to the last one a view touches
int64_t Span(const MatView& v) {
  int64_t last = (v.rows - 1) * v.row_stride + (v.cols - 1) * v.col_stride;
  if (v.batch > 1) last += (v.batch - 1) * v.batch_stride;
  return last + 1;
}

// one fp32 bias row per batch (bias_batch > 1) or one for all
memory::desc BiasDesc(int64_t bias_batch, int64_t bias_batch_stride, int64_t cols) {
  return memory::desc({bias_batch, 1, cols}, memory::data_type::f32,
                      {bias_batch > 1 ? bias_batch_stride : cols, cols, 1});
}

memory::desc Describe(const MatView& v, memory::data_type type) {
  return memory::desc({v.batch, v.rows, v.cols}, type,
                      {v.batch > 1 ? v.batch_stride : v.rows * v.cols, v.row_stride,
                       v.col_stride});
}

}  // namespace

bool CpuHasFastBf16Matmul() {
  // The CPU must have the instructions and the kernel must let this process
  // use them (oneDNN asks for AMX tiles itself), so ask oneDNN which kernel
  // it picks for a bf16 product of the update's size: AMX tiles (Intel
  // Sapphire Rapids and later) or AVX-512 BF16 dot products (AMD Zen 4, Intel
  // Cooper Lake) both run it about twice as fast as fp32 GEMM; anything else
  // emulates bf16 and is slower.
  static const bool fast = [] {
    if (__builtin_cpu_supports("avx512bf16") == 0) return false;
    try {
      dnnl::engine engine(dnnl::engine::kind::cpu, 0);
      memory::desc a({1, 256, 256}, memory::data_type::bf16, memory::format_tag::abc);
      memory::desc c({1, 256, 256}, memory::data_type::f32, memory::format_tag::abc);
      dnnl::matmul::primitive_desc pd(dnnl::matmul::desc(a, a, c), engine);
      return IsNativeBf16Kernel(pd.impl_info_str());
    } catch (const dnnl::error&) {
      return false;
    }
  }();
  return fast;
}

bool IsNativeBf16Kernel(const std::string& impl_info) {
  return impl_info.find("amx") != std::string::npos ||
         impl_info.find("avx512_core_bf16") != std::string::npos;
}

struct Bf16Matmul::Impl {
  dnnl::engine engine{dnnl::engine::kind::cpu, 0};
  dnnl::stream stream{engine};
  std::map<std::vector<int64_t>, dnnl::matmul> primitives;
  std::vector<uint16_t> a_bf16, b_bf16;
};

Bf16Matmul::Bf16Matmul() : impl_(std::make_unique<Impl>()) {}
Bf16Matmul::~Bf16Matmul() = default;
Bf16Matmul::Bf16Matmul(Bf16Matmul&&) noexcept = default;
Bf16Matmul& Bf16Matmul::operator=(Bf16Matmul&&) noexcept = default;

void Bf16Matmul::Run(const MatView& a, const MatView& b, float* out, int64_t out_batch_stride,
                     int64_t out_row_stride, const float* bias, int64_t bias_batch_stride) {
  Impl& m = *impl_;
  const int64_t batch = std::max(a.batch, b.batch);
  if (bias != nullptr && bias_batch_stride != 0 && batch > 1) {
    // oneDNN's AMX matmul takes no per-batch bias (it would fall back to its
    // reference kernel, hundreds of times slower): one product per batch
    for (int64_t i = 0; i < batch; ++i) {
      MatView ai = a, bi = b;
      ai.batch = bi.batch = 1;
      if (a.batch > 1) ai.data += i * a.batch_stride;
      if (b.batch > 1) bi.data += i * b.batch_stride;
      Run(ai, bi, out + i * out_batch_stride, 0, out_row_stride, bias + i * bias_batch_stride, 0);
    }
    return;
  }
  MatView o;
  o.batch = batch, o.rows = a.rows, o.cols = b.cols;
  o.batch_stride = out_batch_stride, o.row_stride = out_row_stride, o.col_stride = 1;
  const int64_t bias_batch = bias != nullptr && bias_batch_stride != 0 ? batch : 1;
  std::vector<int64_t> key{a.batch,        a.rows,       a.cols,         a.batch_stride,
                           a.row_stride,   a.col_stride, b.batch,        b.rows,
                           b.cols,         b.batch_stride, b.row_stride, b.col_stride,
                           o.batch_stride, o.row_stride, bias != nullptr, bias_batch};
  auto it = m.primitives.find(key);
  if (it == m.primitives.end()) {
    memory::desc bias_md;
    if (bias != nullptr) bias_md = BiasDesc(bias_batch, bias_batch_stride, o.cols);
    dnnl::matmul::desc desc(Describe(a, memory::data_type::bf16),
                            Describe(b, memory::data_type::bf16), bias_md,
                            Describe(o, memory::data_type::f32));
    it = m.primitives.emplace(key, dnnl::matmul(dnnl::matmul::primitive_desc(desc, m.engine)))
             .first;
  }
  const int64_t a_span = Span(a), b_span = Span(b);
  if (static_cast<int64_t>(m.a_bf16.size()) < a_span) m.a_bf16.resize(a_span);
  if (static_cast<int64_t>(m.b_bf16.size()) < b_span) m.b_bf16.resize(b_span);
  ToBf16(a.data, m.a_bf16.data(), a_span);
  ToBf16(b.data, m.b_bf16.data(), b_span);
  std::unordered_map<int, memory> args{
      {DNNL_ARG_SRC, memory(Describe(a, memory::data_type::bf16), m.engine, m.a_bf16.data())},
      {DNNL_ARG_WEIGHTS, memory(Describe(b, memory::data_type::bf16), m.engine, m.b_bf16.data())},
      {DNNL_ARG_DST, memory(Describe(o, memory::data_type::f32), m.engine, out)}};
  if (bias != nullptr)
    args.emplace(DNNL_ARG_BIAS, memory(BiasDesc(bias_batch, bias_batch_stride, o.cols), m.engine,
                                       const_cast<float*>(bias)));
  it->second.execute(m.stream, args);
}

}  // namespace aro
