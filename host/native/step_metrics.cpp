// feedrig._native: native step metrics (see step_metrics.hpp). Each block
// names the line of host/feedrig/metrics.py it reproduces.
#include "step_metrics.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace feedrig::batch {

namespace {

// numpy's pairwise_sum for float64 (numpy/_core/src/umath/loops_utils.h.src)
double pairwise(const double* a, std::size_t n) {
  if (n < 8) {
    double res = -0.0;
    for (std::size_t i = 0; i < n; ++i) res += a[i];
    return res;
  }
  if (n <= 128) {
    double r[8];
    for (int j = 0; j < 8; ++j) r[j] = a[j];
    std::size_t i = 8;
    for (; i < n - (n % 8); i += 8) {
      for (int j = 0; j < 8; ++j) r[j] += a[i + static_cast<std::size_t>(j)];
    }
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += a[i];
    return res;
  }
  std::size_t n2 = n / 2;
  n2 -= n2 % 8;
  return pairwise(a, n2) + pairwise(a + n2, n - n2);
}

// _settling(t, dev, tol, t0) over the window; dev[i] = |yw[i] - r_final|
void settling(const double* tw, const double* yw, std::size_t m, double r_final, double tol, double t0,
              double test_length, double& ts, bool& settled) {
  auto dev = [&](std::size_t i) { return std::fabs(yw[i] - r_final); };
  if (dev(m - 1) > tol) {
    ts = test_length;
    settled = false;
    return;
  }
  std::size_t j = m;  // last sample outside
  for (std::size_t i = m - 1; i-- > 0;) {
    if (dev(i) > tol) {
      j = i;
      break;
    }
  }
  if (j == m) {
    ts = 0.0;
    settled = true;
    return;
  }
  const double d0 = dev(j) - tol;
  const double d1 = dev(j + 1) - tol;
  const double frac = d0 != d1 ? d0 / (d0 - d1) : 1.0;
  const double t_cross = tw[j] + frac * (tw[j + 1] - tw[j]);
  ts = t_cross - t0;
  settled = true;
}

// _first_crossing(t, z, level) with z[i] = (yw[i] - initial) / amp; false for None
bool first_crossing(const double* tw, const double* yw, std::size_t m, double initial, double amp, double level,
                    double& out) {
  auto z = [&](std::size_t i) { return (yw[i] - initial) / amp; };
  for (std::size_t k = 0; k < m; ++k) {
    if (z(k) >= level) {
      if (k == 0) {
        out = tw[0];
        return true;
      }
      const double z0 = z(k - 1), z1 = z(k);
      const double frac = z1 != z0 ? (level - z0) / (z1 - z0) : 1.0;
      out = tw[k - 1] + frac * (tw[k] - tw[k - 1]);
      return true;
    }
  }
  return false;
}

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace

double numpy_sum(const double* a, std::size_t n) { return 0.0 + pairwise(a, n); }

StepMetrics step_metrics(const double* t, const double* r, const double* y, const double* cur, std::size_t n,
                         double step_start_s, double amplitude_m, bool faulted, const MetricWeights& w,
                         double* scratch) {
  // _check_time_dt
  if (n < 2) throw std::invalid_argument("t_s must hold at least 2 samples (got " + std::to_string(n) + ")");
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(t[i])) throw std::invalid_argument("t_s must be finite");
  }
  const double period = (t[n - 1] - t[0]) / static_cast<double>(n - 1);
  bool increasing = period > 0.0;
  double max_dev = 0.0;
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double dt = t[i + 1] - t[i];
    if (!(dt > 0.0)) increasing = false;
    const double d = std::fabs(dt - period);
    if (d > max_dev) max_dev = d;
  }
  if (!increasing) throw std::invalid_argument("t_s must be strictly increasing");
  if (max_dev > 1e-6 * period) {
    throw std::invalid_argument("t_s must have a uniform sample period (deviation > 1e-6 of the period)");
  }
  if (!(std::isfinite(w.band) && 0.0 < w.band && w.band < 1.0)) {
    throw std::invalid_argument("band must be in (0, 1) (got " + num(w.band) + ")");
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(r[i])) throw std::invalid_argument("ref_m must be finite");
  }
  const double r_final = r[n - 1];
  const double amp = amplitude_m;
  const double initial = r_final - amp;
  bool y_finite = true;
  for (std::size_t i = 0; i < n; ++i) y_finite = y_finite && std::isfinite(y[i]);
  if (!std::isfinite(amp) || amp == 0.0) {
    throw std::invalid_argument("amplitude_m must be finite and nonzero (got " + num(amp) +
                                "); pass amplitude_m or a reference that steps");
  }
  const double t0 = step_start_s;
  if (!(t[0] <= t0 && t0 < t[n - 1])) {
    throw std::invalid_argument("step_start_s must be in [" + num(t[0]) + ", " + num(t[n - 1]) + ") (got " +
                                num(step_start_s) + ")");
  }
  const double eps = 1e-9 * (t[1] - t[0]);
  std::size_t k0 = 0;  // np.searchsorted(t, t0 - eps, side="left")
  while (k0 < n && t[k0] < t0 - eps) ++k0;
  const double* tw = t + k0;
  const double* rw = r + k0;
  const double* yw = y + k0;
  const std::size_t m = n - k0;
  const double test_length = t[n - 1] - t0;
  const double sgn = amp < 0.0 ? -1.0 : 1.0;

  StepMetrics out;
  out.step_start_s = t0;
  out.amplitude_m = amp;
  out.test_length_s = test_length;
  out.faulted = faulted;
  bool cur_finite = true;
  if (cur != nullptr) {
    out.has_current = true;
    double peak = std::fabs(cur[0]);  // np.abs(cur).max(): NaN propagates
    for (std::size_t i = 0; i < n; ++i) {
      const double a = std::fabs(cur[i]);
      cur_finite = cur_finite && std::isfinite(cur[i]);
      if (std::isnan(a)) {
        peak = a;
        for (std::size_t k = i + 1; k < n; ++k) cur_finite = cur_finite && std::isfinite(cur[k]);
        break;
      }
      if (a > peak) peak = a;
    }
    out.peak_current_a = peak;
  }
  out.finite = y_finite && cur_finite;
  if (!y_finite) {
    out.settling_time_s = out.settling_time_5pct_s = test_length;
    out.settled = out.settled_5pct = false;
    out.overshoot_pct = INFINITY;
    out.rise_time_s = test_length;
    out.rise_reached = false;
    out.iae = out.itae = out.iso = INFINITY;
    out.steady_state_error_m = NAN;
    out.fitness = 0.0;
    return out;
  }
  // _trapz_dx(y, dxw): sum(0.5 * (y[1:] + y[:-1]) * dx); dx[i] = t[k0+i+1] - t[k0+i]
  auto trapz = [&](auto&& f) -> double {
    if (m < 2) return 0.0;
    double prev = f(0);
    for (std::size_t i = 0; i + 1 < m; ++i) {
      const double next = f(i + 1);
      scratch[i] = 0.5 * (next + prev) * (tw[i + 1] - tw[i]);
      prev = next;
    }
    return numpy_sum(scratch, m - 1);
  };
  out.iae = trapz([&](std::size_t i) { return std::fabs(rw[i] - yw[i]); });
  out.itae = trapz([&](std::size_t i) { return (tw[i] - t0) * std::fabs(rw[i] - yw[i]); });
  out.iso = trapz([&](std::size_t i) {
    const double u = sgn * (yw[i] - rw[i]);
    const double up = u > 0.0 ? u : 0.0;  // np.maximum(u, 0.0) (u is finite); squared: the sign of 0 is lost
    return up * up;
  });
  settling(tw, yw, m, r_final, w.band * std::fabs(amp), t0, test_length, out.settling_time_s, out.settled);
  settling(tw, yw, m, r_final, 0.05 * std::fabs(amp), t0, test_length, out.settling_time_5pct_s,
           out.settled_5pct);
  double mx = (yw[0] - r_final) / amp;  // ((yw - r_final) / amp).max(); all finite unless it overflows to inf
  for (std::size_t i = 1; i < m; ++i) {
    const double v = (yw[i] - r_final) / amp;
    if (std::isnan(v) || v > mx) mx = v;
    if (std::isnan(mx)) break;
  }
  out.overshoot_pct = 100.0 * (mx > 0.0 ? mx : 0.0);  // Python max(0.0, mx)
  double t10 = 0.0, t90 = 0.0;
  const bool got10 = first_crossing(tw, yw, m, initial, amp, 0.1, t10);
  const bool got90 = first_crossing(tw, yw, m, initial, amp, 0.9, t90);
  if (!got10 || !got90) {
    out.rise_time_s = test_length;
    out.rise_reached = false;
  } else {
    const double d = t90 - t10;
    out.rise_time_s = d > 0.0 ? d : 0.0;  // Python max(0.0, d)
    out.rise_reached = true;
  }
  const double tail_f = std::ceil(0.05 * static_cast<double>(n));
  const std::size_t n_tail = tail_f < 1.0 ? 1 : static_cast<std::size_t>(tail_f);
  out.steady_state_error_m = r_final - numpy_sum(y + (n - n_tail), n_tail) / static_cast<double>(n_tail);
  // fitness(iae, iso, ts2, faulted=faulted or not finite)
  if (!faulted && out.finite && (out.iae < 0.0 || out.iso < 0.0 || out.settling_time_s < 0.0)) {
    throw std::invalid_argument("iae, iso and t_u must be >= 0");
  }
  if (faulted || !out.finite || !std::isfinite(out.iae) || !std::isfinite(out.iso) ||
      !std::isfinite(out.settling_time_s)) {
    out.fitness = 0.0;
  } else {
    const double denom = w.w1 * out.iae + w.w2 * out.iso + w.w3 * out.settling_time_s;
    out.fitness = 1.0 / (1e-12 > denom ? 1e-12 : denom);
  }
  return out;
}

}  // namespace feedrig::batch
