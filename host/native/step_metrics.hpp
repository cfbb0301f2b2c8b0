// feedrig._native: the step metrics and the paper fitness (Eq. 5) of
// feedrig.metrics.step_metrics, computed natively and bit for bit equal to it.
//
// Equal bit for bit means: the same IEEE operations in the same order as the
// numpy expressions of metrics.py (this file is compiled with
// -ffp-contract=off, no -ffast-math), and numpy's own summation order for its
// sums (np.sum and np.mean of a contiguous float64 array: pairwise summation
// with 8 accumulators over blocks of at most 128, added to the identity 0.0).
// tests/host/test_batch_eval.py compares every key on both paper rigs, on
// faulted, diverged and non-finite traces.
#pragma once

#include <cstddef>

namespace feedrig::batch {

struct StepMetrics {
  double step_start_s = 0.0, amplitude_m = 0.0, test_length_s = 0.0;
  bool finite = false, faulted = false;
  bool has_current = false;
  double peak_current_a = 0.0;  // meaningful with has_current
  double settling_time_s = 0.0, settling_time_5pct_s = 0.0;
  bool settled = false, settled_5pct = false;
  double overshoot_pct = 0.0, rise_time_s = 0.0;
  bool rise_reached = false;
  double iae = 0.0, itae = 0.0, iso = 0.0, steady_state_error_m = 0.0, fitness = 0.0;
};

struct MetricWeights {
  double band = 0.02, w1 = 0.999, w2 = 10.0, w3 = 1.0;
};

// numpy's float64 sum of a[0..n) (np.add.reduce on a contiguous array).
double numpy_sum(const double* a, std::size_t n);

// feedrig.metrics.step_metrics(t, r, y, cur, step_start_s=step_start_s,
// amplitude_m=amplitude_m, faulted=faulted, band/w1/w2/w3) for arrays of n
// samples (cur may be null). `scratch` holds at least 2 * n doubles.
// Throws std::invalid_argument with metrics.py's message where it raises ValueError.
StepMetrics step_metrics(const double* t, const double* r, const double* y, const double* cur, std::size_t n,
                         double step_start_s, double amplitude_m, bool faulted, const MetricWeights& w,
                         double* scratch);

}  // namespace feedrig::batch
