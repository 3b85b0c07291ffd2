// Matrix products with bf16 inputs and fp32 accumulation and output, through
// oneDNN, for the SAC update's large products. On CPUs with AMX (Intel
// Sapphire Rapids and later) or AVX-512 BF16 (AMD Zen 4) oneDNN runs them
// about twice as fast as fp32 GEMM; the inputs lose their low 16 bits (about 3
// significant digits), the sums do not. Torch-free: operands are raw fp32
// memory with explicit strides, so transposed and narrowed views need no
// copies.
#ifndef ARO_CORE_RL_BF16_MATMUL_H_
#define ARO_CORE_RL_BF16_MATMUL_H_

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace aro {

// A [batch, rows, cols] fp32 view; batch 1 with any batch_stride is a plain
// matrix, and a batch-1 operand against a batch-2 one is broadcast.
struct MatView {
  const float* data = nullptr;
  int64_t batch = 1, rows = 0, cols = 0;
  int64_t batch_stride = 0, row_stride = 0, col_stride = 1;
};

// True when oneDNN runs bf16 products on a native bf16 kernel in this process:
// AMX tiles (the CPU has amx_bf16 and the kernel allows it) or AVX-512 BF16
// dot products (avx512_bf16, e.g. AMD Zen 4). Without either, oneDNN
// emulates bf16 and the products are slower than fp32 GEMM. Decided once per
// process.
bool CpuHasFastBf16Matmul();

// Whether a oneDNN implementation name (primitive_desc::impl_info_str, e.g.
// "brg:avx512_core_amx" or "brg:avx512_core_bf16") is such a kernel.
bool IsNativeBf16Kernel(const std::string& impl_info);

class Bf16Matmul {
 public:
  Bf16Matmul();
  ~Bf16Matmul();
  Bf16Matmul(Bf16Matmul&&) noexcept;
  Bf16Matmul& operator=(Bf16Matmul&&) noexcept;

  // out = a . b (+ bias, one row of out.cols per batch, broadcast over rows;
  // bias_batch_stride 0 shares it). out must be densely packed per batch
  // (row_stride == cols, col_stride 1) or a strided view; a and b are
  // rounded to bf16 (nearest even) into scratch buffers first.
  void Run(const MatView& a, const MatView& b, float* out, int64_t out_batch_stride,
           int64_t out_row_stride, const float* bias = nullptr, int64_t bias_batch_stride = 0);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aro

#endif  // ARO_CORE_RL_BF16_MATMUL_H_
