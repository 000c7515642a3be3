// libtorch's native backward kernels and a one-pass Adam update for descry's `tch` backend
// (cargo feature `tch`; compiled by nn/build.rs against the libtorch that torch-sys
// links, and called from libtorch.rs).
//
// The `tch` crate exposes neither `at::convolution_backward` nor
// `at::native_batch_norm_backward`, the kernels PyTorch's autograd runs for a convolution and
// a training-mode batch norm: without them burn differentiates a convolution as two other
// convolutions and a batch norm as a dozen tensor operations.
//
// Every function returns 0 on success. On failure it returns 1 and writes libtorch's message
// (truncated) into `err`; the caller then falls back to burn's own rules.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <array>
#include <cmath>
#include <cstring>
#include <exception>

namespace {

void write_error(char* err, size_t len, const char* what) {
  if (len == 0) return;
  std::strncpy(err, what, len - 1);
  err[len - 1] = '\0';
}

// A result tensor handed to Rust (owned there by `tch::Tensor::from_ptr`), or null.
at::Tensor* hand_over(const at::Tensor& t, bool wanted) {
  return wanted ? new at::Tensor(t) : nullptr;
}

// One Adam step in place over the elements [begin, end) of a parameter, its gradient and both
// moments (burn's arithmetic, see adam.rs). The four arrays are distinct (`__restrict`):
// without that promise the compiler cannot vectorise the loop and runs it one element at a
// time, about 3x slower. On x86-64 a second copy built for AVX2 (8 lanes instead of SSE2's 4)
// is chosen at load time where the processor has it; square root and division are exact in
// both, so both give the same bits.
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
__attribute__((target_clones("avx2", "default")))
#endif
void adam_in_place(float* __restrict p, const float* __restrict g, float* __restrict m, float* __restrict v,
                   int64_t begin, int64_t end, float beta_1, float beta_2, float lr, float factor, float eps,
                   float l2, float keep) {
  for (int64_t i = begin; i < end; ++i) {
    const float gi = g[i] + l2 * p[i];
    const float mi = beta_1 * m[i] + (1.0f - beta_1) * gi;
    const float vi = beta_2 * v[i] + (1.0f - beta_2) * gi * gi;
    m[i] = mi;
    v[i] = vi;
    p[i] = p[i] * keep - lr * (mi * factor / (std::sqrt(vi) + eps));
  }
}

}  // namespace

extern "C" {

// Input and weight gradients of a 2-d convolution (or transposed convolution) without bias,
// from the gradient of its output: libtorch's `convolution_backward` (oneDNN on the CPU).
// `stride`, `padding`, `dilation` and `output_padding` have two entries each.
int descry_convolution_backward(const at::Tensor* grad_output, const at::Tensor* input, const at::Tensor* weight,
                                const int64_t* stride, const int64_t* padding, const int64_t* dilation,
                                int transposed, const int64_t* output_padding, int64_t groups, int want_input,
                                int want_weight, at::Tensor** grad_input, at::Tensor** grad_weight, char* err,
                                size_t err_len) {
  try {
    auto grads = at::convolution_backward(*grad_output, *input, *weight, std::nullopt, at::IntArrayRef(stride, 2),
                                          at::IntArrayRef(padding, 2), at::IntArrayRef(dilation, 2), transposed != 0,
                                          at::IntArrayRef(output_padding, 2), groups,
                                          std::array<bool, 3>{want_input != 0, want_weight != 0, false});
    *grad_input = hand_over(std::get<0>(grads), want_input != 0);
    *grad_weight = hand_over(std::get<1>(grads), want_weight != 0);
    return 0;
  } catch (const std::exception& e) {
    write_error(err, err_len, e.what());
    return 1;
  }
}

// Gradients of a training-mode batch norm (input, γ, β) from the gradient of its output,
// given the batch mean and inverse standard deviation the forward used: libtorch's
// `native_batch_norm_backward`.
int descry_batch_norm_backward(const at::Tensor* grad_output, const at::Tensor* input, const at::Tensor* gamma,
                               const at::Tensor* mean, const at::Tensor* inv_std, double epsilon,
                               at::Tensor** grad_input, at::Tensor** grad_gamma, at::Tensor** grad_beta, char* err,
                               size_t err_len) {
  try {
    auto grads = at::native_batch_norm_backward(*grad_output, *input, *gamma, std::nullopt, std::nullopt, *mean,
                                                *inv_std, true, epsilon, std::array<bool, 3>{true, true, true});
    *grad_input = hand_over(std::get<0>(grads), true);
    *grad_gamma = hand_over(std::get<1>(grads), true);
    *grad_beta = hand_over(std::get<2>(grads), true);
    return 0;
  } catch (const std::exception& e) {
    write_error(err, err_len, e.what());
    return 1;
  }
}

// One Adam step in a single pass over parameter, gradient and both moments (burn's
// arithmetic, see adam.rs): g' = g + l2·p, m ← β₁m + (1−β₁)g', v ← β₂v + (1−β₂)g'²,
// p ← keep·p − lr·m·factor/(√v + eps). With `in_place` the new values overwrite `param`,
// `moment_1` and `moment_2` (which must then be contiguous and nobody else's) and the out
// slots stay null; otherwise copies are updated and written to the out slots. Every tensor
// is `f32` with the parameter's number of elements, and no two share memory.
int descry_adam_step(const at::Tensor* param, const at::Tensor* grad, const at::Tensor* moment_1,
                     const at::Tensor* moment_2, float beta_1, float beta_2, float lr, float factor, float eps,
                     float l2, float keep, int in_place, at::Tensor** param_out, at::Tensor** moment_1_out,
                     at::Tensor** moment_2_out, char* err, size_t err_len) {
  try {
    const int64_t n = param->numel();
    for (const at::Tensor* t : {param, grad, moment_1, moment_2}) {
      TORCH_CHECK(t->scalar_type() == at::kFloat, "Adam: every operand must be f32");
      TORCH_CHECK(t->numel() == n, "Adam: operands differ in size");
      TORCH_CHECK(!in_place || t == grad || t->is_contiguous(), "Adam: in-place operands must be contiguous");
    }
    const at::Tensor* operands[] = {param, grad, moment_1, moment_2};
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b)
        TORCH_CHECK(n == 0 || operands[a]->data_ptr() != operands[b]->data_ptr(), "Adam: operands share memory");
    auto g = grad->contiguous();
    at::Tensor p = in_place ? *param : param->clone(at::MemoryFormat::Contiguous);
    at::Tensor m = in_place ? *moment_1 : moment_1->clone(at::MemoryFormat::Contiguous);
    at::Tensor v = in_place ? *moment_2 : moment_2->clone(at::MemoryFormat::Contiguous);
    float* pd = p.data_ptr<float>();
    const float* gs = g.data_ptr<float>();
    float* md = m.data_ptr<float>();
    float* vd = v.data_ptr<float>();
    at::parallel_for(0, n, 1 << 15, [&](int64_t begin, int64_t end) {
      adam_in_place(pd, gs, md, vd, begin, end, beta_1, beta_2, lr, factor, eps, l2, keep);
    });
    *param_out = hand_over(p.view(param->sizes()), !in_place);
    *moment_1_out = hand_over(m.view(param->sizes()), !in_place);
    *moment_2_out = hand_over(v.view(param->sizes()), !in_place);
    return 0;
  } catch (const std::exception& e) {
    write_error(err, err_len, e.what());
    return 1;
  }
}

}  // extern "C"
