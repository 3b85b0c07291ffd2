// Bf16Matmul against a double-precision product of the same bf16-rounded
// inputs, on the operand layouts the SAC update uses: transposed weights, a
// shared input broadcast over both critics, per-critic biases, a column
// range of a wider matrix.
#include "core/rl/bf16_matmul.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

namespace aro {
namespace {

float Bf16(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof(u));
  u += 0x7fffu + ((u >> 16) & 1u);
  u &= 0xffff0000u;
  std::memcpy(&f, &u, sizeof(f));
  return f;
}

float At(const MatView& v, int64_t b, int64_t r, int64_t c) {
  return v.data[(v.batch > 1 ? b * v.batch_stride : 0) + r * v.row_stride + c * v.col_stride];
}

// max |out - ref| over max |ref|, with ref from bf16-rounded (or exact) inputs
double RelativeError(const MatView& a, const MatView& b, const std::vector<float>& out,
                     const float* bias, int64_t bias_stride, bool round) {
  const int64_t batch = std::max(a.batch, b.batch);
  double err = 0, scale = 0;
  for (int64_t n = 0; n < batch; ++n)
    for (int64_t i = 0; i < a.rows; ++i)
      for (int64_t j = 0; j < b.cols; ++j) {
        double ref = bias != nullptr ? bias[n * bias_stride + j] : 0.0;
        for (int64_t k = 0; k < a.cols; ++k) {
          float x = At(a, n, i, k), y = At(b, n, k, j);
          ref += round ? double(Bf16(x)) * Bf16(y) : double(x) * y;
        }
        scale = std::max(scale, std::fabs(ref));
        err = std::max(err, std::fabs(out[(n * a.rows + i) * b.cols + j] - ref));
      }
  return err / scale;
}

std::vector<float> Random(size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> d;
  std::vector<float> v(n);
  for (auto& x : v) x = d(rng);
  return v;
}

TEST(Bf16MatmulTest, TransposedWeightsAndARowBias) {
  const int64_t M = 37, K = 53, N = 29;
  std::vector<float> x = Random(M * K, 1), w = Random(N * K, 2), bias = Random(N, 3);
  MatView a{x.data(), 1, M, K, 0, K, 1};
  MatView wt{w.data(), 1, K, N, 0, 1, K};  // w is [N, K]: its transpose
  std::vector<float> out(M * N);
  Bf16Matmul mm;
  mm.Run(a, wt, out.data(), 0, N, bias.data(), 0);
  EXPECT_LT(RelativeError(a, wt, out, bias.data(), 0, /*round=*/true), 1e-5);
  // the inputs were rounded: the exact fp32 product is further away
  EXPECT_GT(RelativeError(a, wt, out, bias.data(), 0, /*round=*/false), 1e-4);
}

TEST(Bf16MatmulTest, BroadcastInputPerBatchBiasAndAColumnRange) {
  const int64_t M = 16, K = 40, N = 24, In = 48;
  std::vector<float> x = Random(M * K, 4), w = Random(2 * N * K, 5), bias = Random(2 * N, 6);
  MatView shared{x.data(), 1, M, K, 0, K, 1};
  MatView w2t{w.data(), 2, K, N, N * K, 1, K};
  std::vector<float> out(2 * M * N);
  Bf16Matmul mm;
  mm.Run(shared, w2t, out.data(), M * N, N, bias.data(), N);
  EXPECT_LT(RelativeError(shared, w2t, out, bias.data(), N, true), 1e-5);
  // the same call again reuses its primitive and gives the same result
  std::vector<float> again(out.size());
  mm.Run(shared, w2t, again.data(), M * N, N, bias.data(), N);
  EXPECT_EQ(out, again);

  // columns [In - 8, In) of a [2, K, In] block, as the gradient to the action
  std::vector<float> wide = Random(2 * K * In, 7), d = Random(2 * M * K, 8);
  MatView dv{d.data(), 2, M, K, M * K, K, 1};
  MatView cols{wide.data() + In - 8, 2, K, 8, K * In, In, 1};
  std::vector<float> dx(2 * M * 8);
  mm.Run(dv, cols, dx.data(), M * 8, 8);
  EXPECT_LT(RelativeError(dv, cols, dx, nullptr, 0, true), 1e-5);
}

TEST(Bf16MatmulTest, AutoPicksBf16OnlyOnNativeBf16Kernels) {
  // oneDNN 2.6's kernel names: AMX tiles and AVX-512 BF16 are native, the
  // plain AVX-512 and AVX2 kernels (which emulate bf16) and the reference
  // kernel are not
  EXPECT_TRUE(IsNativeBf16Kernel("brg:avx512_core_amx"));
  EXPECT_TRUE(IsNativeBf16Kernel("brg:avx512_core_bf16"));
  EXPECT_FALSE(IsNativeBf16Kernel("brg:avx512_core"));
  EXPECT_FALSE(IsNativeBf16Kernel("gemm:jit"));
  EXPECT_FALSE(IsNativeBf16Kernel("ref:any"));
  // every CPU with AVX-512 BF16 has a native kernel in oneDNN 2.6 (with AMX
  // too, a process denied the tiles still gets avx512_core_bf16)
  EXPECT_EQ(CpuHasFastBf16Matmul(), __builtin_cpu_supports("avx512bf16") != 0);
}

}  // namespace
}  // namespace aro
