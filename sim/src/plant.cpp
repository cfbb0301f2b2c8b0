#include "feedrig/sim/plant.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "feedrig/sim/zoh.hpp"

namespace feedrig::sim {

// ---------------------------------------------------------------- NoiseSource

namespace {

std::uint64_t splitmix64(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

constexpr double kPi = 3.14159265358979323846;

// Four doubles as one vector (GCC/Clang vector extension: element-wise IEEE
// arithmetic, no contraction into FMA since no clone enables FMA). may_alias:
// it reads and writes double arrays.
typedef double V4 __attribute__((vector_size(32), may_alias));

// Column C of [x; u] (C < NX: a state, else an input).
template <int NX, int C>
inline double column_value(const double* x, const double* u) {
  if constexpr (C < NX) {
    return x[C];
  } else {
    return u[C - NX];
  }
}

// acc += the block of K (1..4) columns from C: ((c0 v0 + c1 v1) + c2 v2) + c3 v3,
// rows four at a time (RB row blocks).
template <int NX, int RB, int C, int K>
inline void add_block(const V4* __restrict m, const double* x, const double* __restrict u,
                      V4* __restrict acc) {
  static_assert(K >= 1 && K <= 4 && C % 4 == 0, "blocks of up to 4 columns from a multiple of 4");
  const double s0 = column_value<NX, C>(x, u);
  const double s1 = K > 1 ? column_value<NX, C + (K > 1 ? 1 : 0)>(x, u) : 0.0;
  const double s2 = K > 2 ? column_value<NX, C + (K > 2 ? 2 : 0)>(x, u) : 0.0;
  const double s3 = K > 3 ? column_value<NX, C + (K > 3 ? 3 : 0)>(x, u) : 0.0;
  const V4 v0 = {s0, s0, s0, s0}, v1 = {s1, s1, s1, s1}, v2 = {s2, s2, s2, s2}, v3 = {s3, s3, s3, s3};
  const V4* __restrict c0 = m + C * RB;
  for (int j = 0; j < RB; ++j) {
    V4 p = c0[j] * v0;
    if constexpr (K > 1) p = p + c0[RB + j] * v1;
    if constexpr (K > 2) p = p + c0[2 * RB + j] * v2;
    if constexpr (K > 3) p = p + c0[3 * RB + j] * v3;
    acc[j] += p;
  }
}

// x_next[0..NX) = [ad bd] [x; u] with m the packed, zero-padded, column-major
// matrix (leading dimension LD = round4(NX), NC = round4(NX + 4) columns), for
// a plant of N modes (NX = 2N + 2 states), reading only the first NU inputs
// (the others are zero). The sizes are compile-time constants so each
// (N, NU) gets a fully unrolled kernel with the accumulator in registers;
// `out` may be `x`. Four columns at a time into a row-block accumulator:
// acc += ((c0 v0 + c1 v1) + c2 v2) + c3 v3, the per-element operation order
// fixed, so the result does not depend on the vector width the compiler picks.
// Built for AVX2 and baseline x86-64 (picked at load time) where the compiler
// supports it; FMA is never enabled, so both clones round identically.
//
// Why leaving inputs out (and the zero padding) changes no bit: the
// accumulator starts at +0 and, in round-to-nearest, a sum is -0 only when both
// addends are -0, so it is never -0; a dropped term c * 0 is +-0, and p + (+-0)
// equals p for every p except p = -0, where the block's p then goes into an
// accumulator that is never -0, giving the same sum either way. So the NU = 1
// kernel returns exactly what the NU = 4 kernel returns when u[1..3] are zero.
template <int N, int NU>
#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
void step_kernel(const double* __restrict m_in, const double* x_in, const double* __restrict u,
                 double* out_in) {
  static_assert(NU >= 1 && NU <= kNumInputs, "the voltage input is always read");
  constexpr int kNx = 2 * N + 2;
  constexpr int kRb = detail::round4(kNx) / 4;  // row blocks of 4 (the leading dimension / 4)
  // m: 64-byte aligned (PackedSystem); x and out: 32-byte aligned (Plant::x_), so
  // every vector move is whole (generic tuning splits unaligned 256-bit ones,
  // and a split store cannot forward to the next tick's whole load)
  const V4* __restrict m = static_cast<const V4*>(__builtin_assume_aligned(m_in, 64));
  const double* x = static_cast<const double*>(__builtin_assume_aligned(x_in, 32));
  double* out = static_cast<double*>(__builtin_assume_aligned(out_in, 32));
  V4 acc[kRb];
  for (int j = 0; j < kRb; ++j) acc[j] = V4{0.0, 0.0, 0.0, 0.0};
  // the blocks of states alone, read straight from x (a copy of x and u into
  // one array would be stored as scalars and loaded wide: a store-forwarding
  // stall every tick). A loop, not add_block per block: unrolling every block
  // at compile time measured slower (plant_bench realistic 170 -> 250 ns)
  constexpr int kStateCols = kNx / 4 * 4;
  for (int c = 0; c < kStateCols; c += 4) {
    const double s0 = x[c], s1 = x[c + 1], s2 = x[c + 2], s3 = x[c + 3];
    const V4 x0 = {s0, s0, s0, s0}, x1 = {s1, s1, s1, s1}, x2 = {s2, s2, s2, s2}, x3 = {s3, s3, s3, s3};
    const V4* __restrict c0 = m + c * kRb;
    for (int j = 0; j < kRb; ++j) {
      acc[j] += ((c0[j] * x0 + c0[kRb + j] * x1) + c0[2 * kRb + j] * x2) + c0[3 * kRb + j] * x3;
    }
  }
  // then the last states with the inputs read (1..7 columns, one or two blocks);
  // the inputs past NU are zero terms, left out
  constexpr int kTail = kNx + NU - kStateCols;
  add_block<kNx, kRb, kStateCols, (kTail < 4 ? kTail : 4)>(m, x, u, acc);
  if constexpr (kTail > 4) {
    add_block<kNx, kRb, kStateCols + 4, kTail - 4>(m, x, u, acc);
  }
  // whole vectors out, then the last two states (NX = 2N + 2 is even) if NX % 4 == 2
  V4* outv = reinterpret_cast<V4*>(out);
  for (int j = 0; j < kNx / 4; ++j) outv[j] = acc[j];
  if constexpr (kNx % 4 != 0) {
    static_assert(kNx % 4 == 2, "an even state count");
    out[kNx - 2] = acc[kRb - 1][0];
    out[kNx - 1] = acc[kRb - 1][1];
  }
}

template <int NU, int... I>
constexpr std::array<detail::StepKernel, sizeof...(I)> kernel_table(std::integer_sequence<int, I...>) {
  return {&step_kernel<I + 1, NU>...};
}

}  // namespace

namespace detail {
StepKernel kernel_for(int n_modes, bool voltage_only) {
  static constexpr auto one = kernel_table<1>(std::make_integer_sequence<int, kMaxModes>{});
  static constexpr auto all = kernel_table<kNumInputs>(std::make_integer_sequence<int, kMaxModes>{});
  if (n_modes < 1 || n_modes > kMaxModes) return nullptr;
  return (voltage_only ? one : all)[static_cast<std::size_t>(n_modes - 1)];
}
}  // namespace detail

namespace {

// sum_k phi[k] q[k], k = 0..n-1, in index order.
double dot_in_order(const ModeVector& phi, const double* q, int n) {
  double s = 0.0;
  for (int k = 0; k < n; ++k) s += phi[k] * q[k];
  return s;
}

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("Plant: " + what);
}

void require(bool ok, const std::string& what) {
  if (!ok) bad(what);
}

bool finite_nonneg(double v) { return std::isfinite(v) && v >= 0.0; }
bool finite_pos(double v) { return std::isfinite(v) && v > 0.0; }

}  // namespace

void NoiseSource::seed_with(std::uint64_t seed) {
  std::uint64_t s = seed;
  for (auto& w : s_) w = splitmix64(s);
  has_spare_ = false;
  spare_ = 0.0;
}

std::uint64_t NoiseSource::next_u64() {  // xoshiro256** 1.0
  const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
  const std::uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = rotl(s_[3], 45);
  return result;
}

double NoiseSource::uniform_pm1() {
  // 53 random bits -> k in [0, 2^53); k * 2^-52 - 1 is exact and lies in [-1, 1).
  const double k = static_cast<double>(next_u64() >> 11);
  return k * 0x1.0p-52 - 1.0;
}

double NoiseSource::normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  double u, v, s;
  do {
    u = uniform_pm1();
    v = uniform_pm1();
    s = u * u + v * v;
  } while (s >= 1.0 || s == 0.0);
  const double f = std::sqrt(-2.0 * std::log(s) / s);
  spare_ = v * f;
  has_spare_ = true;
  return u * f;
}

// ---------------------------------------------------------------------- Plant

Plant::Plant(const PlantConfig& config) : cfg_(config) {
  const ModalModel& mm = cfg_.mechanics;
  const MotorConfig& mo = cfg_.motor;
  const PowerStageConfig& ps = cfg_.power_stage;

  require(finite_pos(cfg_.tick_s), "tick_s must be finite and > 0");
  require(finite_pos(mo.resistance_ohm), "motor resistance must be finite and > 0");
  require(finite_pos(mo.inductance_h), "motor inductance must be finite and > 0");
  require(finite_pos(mo.thrust_constant_n_per_a), "thrust constant must be finite and > 0");
  require(finite_nonneg(mo.back_emf_v_s_per_m), "back-EMF constant must be finite and >= 0");
  require(finite_nonneg(mo.ripple_amplitude_n), "ripple amplitude must be finite and >= 0");
  require(std::isfinite(mo.ripple_phase_rad), "ripple phase must be finite");
  require(finite_nonneg(mo.ripple_per_a_n_per_a), "current ripple must be finite and >= 0");
  require((mo.ripple_amplitude_n == 0.0 && mo.ripple_per_a_n_per_a == 0.0) || finite_pos(mo.pole_pitch_m),
          "pole pitch must be finite and > 0 when ripple is on");
  require(mo.power_factor == 1.0 || mo.power_factor == 1.5, "power factor must be 1 or 1.5");
  require(ps.modulation_factor > 0.0 && ps.modulation_factor <= 1.0, "modulation factor must lie in (0, 1]");
  const CurrentSensorConfig& cs = cfg_.current_sensor;
  require(finite_nonneg(cs.noise_sigma_a), "current sensor noise must be finite and >= 0");
  require(finite_nonneg(cs.resolution_a), "current sensor resolution must be finite and >= 0");
  require(cs.latency_ticks <= kMaxLatencyTicks && cfg_.encoder.latency_ticks <= kMaxLatencyTicks,
          "sensor latency must be <= " + std::to_string(kMaxLatencyTicks) + " ticks");
  require(finite_nonneg(ps.lag_s), "inverter lag must be finite and >= 0");
  require(ps.bus_voltage_v > 0.0 && !std::isnan(ps.bus_voltage_v),
          "bus voltage must be > 0 (+inf = ideal)");
  require(finite_nonneg(ps.dead_time_s), "dead time must be finite and >= 0");
  require(ps.dead_time_s == 0.0 || std::isfinite(ps.bus_voltage_v),
          "dead time needs a finite bus voltage");
  require(finite_pos(ps.switching_hz), "switching frequency must be finite and > 0");
  require(ps.dead_time_s * ps.switching_hz < 0.5, "dead time must be < half a PWM period");
  require(finite_pos(ps.dead_time_band_a), "dead-time current band must be finite and > 0");
  require(finite_nonneg(cfg_.friction.coulomb_n), "Coulomb friction must be finite and >= 0");
  require(finite_nonneg(cfg_.friction.viscous_n_s_per_m),
          "viscous friction must be finite and >= 0");
  const FrictionConfig& fr = cfg_.friction;
  lugre_ = fr.model == FrictionModel::kLuGre;
  if (lugre_) {
    require(finite_pos(fr.coulomb_n), "LuGre friction needs a Coulomb force > 0");
    require(fr.static_n == 0.0 || (std::isfinite(fr.static_n) && fr.static_n >= fr.coulomb_n),
            "LuGre static (break-away) force must be >= the Coulomb force (0 = equal)");
    require(finite_pos(fr.stribeck_velocity_m_s), "LuGre Stribeck velocity must be finite and > 0");
    require(finite_pos(fr.stiffness_n_per_m), "LuGre stiffness sigma0 must be finite and > 0");
    require(finite_nonneg(fr.damping_n_s_per_m), "LuGre damping sigma1 must be finite and >= 0");
  }
  require(finite_nonneg(cfg_.encoder.resolution_m), "encoder resolution must be finite and >= 0");
  require(finite_nonneg(cfg_.interferometer.resolution_m),
          "interferometer resolution must be finite and >= 0");
  require(finite_nonneg(cfg_.interferometer.noise_sigma_m),
          "interferometer noise must be finite and >= 0");
  require(cfg_.interferometer.divider >= 1, "interferometer divider must be >= 1");

  const Eigen::Index n = mm.omega_rad_s.size();
  require(n >= 1 && n <= kMaxModes,
          "mechanics must have 1.." + std::to_string(kMaxModes) + " modes, has " +
              std::to_string(n));
  require(mm.omega_rad_s.allFinite() && (mm.omega_rad_s.array() >= 0.0).all(),
          "mode frequencies must be finite and >= 0");
  require(mm.damping.size() == 0 || (mm.damping.rows() == n && mm.damping.cols() == n),
          "modal damping must be n x n (or empty for none)");
  require(mm.damping.allFinite(), "modal damping must be finite");
  for (const auto& [name, shape] : mm.shapes) {
    require(shape.size() == n, "shape '" + name + "' must have one entry per mode");
    require(shape.allFinite(), "shape '" + name + "' must be finite");
    shapes_[name] = shape;
  }
  auto shape_of = [&](const std::string& p) -> ModeVector {
    auto it = mm.shapes.find(p);
    require(it != mm.shapes.end(), "mechanics lacks point '" + p + "'");
    return it->second;
  };
  n_ = static_cast<int>(n);
  nx_ = 2 * n_ + 2;
  dt_ = cfg_.tick_s;
  phi_motor_ = shape_of("motor");
  const ModeVector phi_guide = shape_of("guide");
  const ModeVector phi_payload = shape_of("payload");
  phi_encoder_ = shape_of(cfg_.encoder.point);
  phi_mirror_ = shape_of(cfg_.interferometer.point);
  omega2_ = mm.omega_rad_s.array().square().matrix();

  // Continuous system, enabled power stage.
  const int iq = 0, iv = n_, ii = 2 * n_, iu = 2 * n_ + 1;
  no_lag_ = ps.lag_s == 0.0;
  // The continuous system of one modal model and its exact ZOH discretisations,
  // enabled (all states) and open winding (mechanics only).
  struct Discrete {
    StateMatrix ad_on, ad_off;
    InputMatrix bd_on, bd_off;
  };
  const auto discretise = [&](const ModalModel& model, const ModeVector& w2, const Eigen::VectorXd& pg,
                              const Eigen::VectorXd& pm, const Eigen::VectorXd& pp) {
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(nx_, nx_);
    Eigen::MatrixXd b = Eigen::MatrixXd::Zero(nx_, kNumInputs);
    a.block(iq, iv, n_, n_).setIdentity();
    a.block(iv, iq, n_, n_) = -Eigen::MatrixXd(w2.asDiagonal());
    Eigen::MatrixXd d = Eigen::MatrixXd::Zero(n_, n_);
    if (model.damping.size() != 0) d = model.damping;
    d += cfg_.friction.viscous_n_s_per_m * pg * pg.transpose();
    a.block(iv, iv, n_, n_) = -d;
    a.block(iv, ii, n_, 1) = mo.thrust_constant_n_per_a * pm;
    a(ii, ii) = -mo.resistance_ohm / mo.inductance_h;
    a.block(ii, iv, 1, n_) = -(mo.back_emf_v_s_per_m / mo.inductance_h) * pm.transpose();
    if (no_lag_) {
      b(ii, 0) = 1.0 / mo.inductance_h;  // u_inv = u_in, u_inv row stays 0
    } else {
      a(ii, iu) = 1.0 / mo.inductance_h;
      a(iu, iu) = -1.0 / ps.lag_s;
      b(iu, 0) = 1.0 / ps.lag_s;
    }
    b.block(iv, 1, n_, 1) = pp;
    b.block(iv, 2, n_, 1) = pm;
    b.block(iv, 3, n_, 1) = pg;

    Discrete r;
    const ZohSystem on = zoh_discretise(a, b, dt_);
    r.ad_on = on.ad;
    r.bd_on = on.bd;
    // Open winding (enable = 0): the current and inverter states are held at 0,
    // so only the mechanical block evolves, driven by the force inputs.
    const ZohSystem off = zoh_discretise(a.topLeftCorner(2 * n_, 2 * n_),
                                         b.topRows(2 * n_).rightCols(kNumInputs - 1), dt_);
    r.ad_off = StateMatrix::Zero(nx_, nx_);
    r.bd_off = InputMatrix::Zero(nx_, kNumInputs);
    r.ad_off.topLeftCorner(2 * n_, 2 * n_) = off.ad;
    r.bd_off.topRows(2 * n_).rightCols(kNumInputs - 1) = off.bd;
    require(r.ad_on.allFinite() && r.bd_on.allFinite() && r.ad_off.allFinite() && r.bd_off.allFinite(),
            "discretisation produced non-finite matrices");
    return r;
  };
  const Eigen::VectorXd pg = phi_guide;
  const Eigen::VectorXd pm = phi_motor_;
  {
    Discrete r = discretise(mm, omega2_, pg, pm, Eigen::VectorXd(phi_payload));
    ad_on_ = r.ad_on;
    bd_on_ = r.bd_on;
    ad_off_ = r.ad_off;
    bd_off_ = r.bd_off;
  }

  ld_ = detail::round4(nx_);
  ncols_ = detail::round4(nx_ + kNumInputs);
  auto pack = [&](const StateMatrix& ad, const InputMatrix& bd, detail::PackedSystem& pk) {
    pk.m.fill(0.0);
    for (int c = 0; c < nx_; ++c) {
      for (int r = 0; r < nx_; ++r) pk.m[static_cast<std::size_t>(c * ld_ + r)] = ad(r, c);
    }
    for (int c = 0; c < kNumInputs; ++c) {
      for (int r = 0; r < nx_; ++r) pk.m[static_cast<std::size_t>((nx_ + c) * ld_ + r)] = bd(r, c);
    }
  };
  pack(ad_on_, bd_on_, pk_on_);
  pack(ad_off_, bd_off_, pk_off_);

  // Guide velocity at the end of a tick, for the stick/slip friction law.
  cv_ad_on_ = (pg.transpose() * Eigen::MatrixXd(ad_on_).middleRows(iv, n_)).transpose();
  cv_ad_off_ = (pg.transpose() * Eigen::MatrixXd(ad_off_).middleRows(iv, n_)).transpose();
  cv_bd_on_ = (pg.transpose() * Eigen::MatrixXd(bd_on_).middleRows(iv, n_)).transpose();
  cv_bd_off_ = (pg.transpose() * Eigen::MatrixXd(bd_off_).middleRows(iv, n_)).transpose();
  coulomb_n_ = lugre_ ? 0.0 : cfg_.friction.coulomb_n;
  require(coulomb_n_ == 0.0 || (cv_bd_on_[3] > 0.0 && cv_bd_off_[3] > 0.0),
          "Coulomb friction needs a guide point that moves with the rigid body");
  phi_guide_ = pg;
  if (lugre_) {
    // Guide position at the end of a tick, for the LuGre solve.
    cx_ad_on_ = (pg.transpose() * Eigen::MatrixXd(ad_on_).middleRows(iq, n_)).transpose();
    cx_ad_off_ = (pg.transpose() * Eigen::MatrixXd(ad_off_).middleRows(iq, n_)).transpose();
    cx_bd_on_ = (pg.transpose() * Eigen::MatrixXd(bd_on_).middleRows(iq, n_)).transpose();
    cx_bd_off_ = (pg.transpose() * Eigen::MatrixXd(bd_off_).middleRows(iq, n_)).transpose();
    require(cx_bd_on_[3] > 0.0 && cx_bd_off_[3] > 0.0,
            "LuGre friction needs a guide point that moves with the rigid body");
    lg_fc_ = fr.coulomb_n;
    lg_fs_ = fr.static_n == 0.0 ? fr.coulomb_n : fr.static_n;
    lg_vs_ = fr.stribeck_velocity_m_s;
    lg_s0_ = fr.stiffness_n_per_m;
    lg_s1_ = fr.damping_n_s_per_m;
  }

  vbus_ = ps.bus_voltage_v;
  dead_time_gain_v_ = ps.dead_time_s > 0.0 ? vbus_ * ps.dead_time_s * ps.switching_hz : 0.0;
  dead_time_band_a_ = ps.dead_time_band_a;
  ripple_a_ = mo.ripple_amplitude_n;
  ripple_kr_ = mo.ripple_per_a_n_per_a;
  ripple_k_ = (ripple_a_ > 0.0 || ripple_kr_ > 0.0) ? 2.0 * kPi / mo.pole_pitch_m : 0.0;
  u_max_v_ = ps.modulation_factor == 1.0 ? vbus_ : ps.modulation_factor * vbus_;
  enc_delay_ = cfg_.encoder.latency_ticks;
  cur_delay_ = cs.latency_ticks;
  cur_sigma_ = cs.noise_sigma_a;
  cur_res_ = cs.resolution_a;
  cur_sensed_ = cur_sigma_ > 0.0 || cur_res_ > 0.0 || cur_delay_ > 0;
  hist_on_ = enc_delay_ > 0 || cur_sensed_;
  ripple_on_ = ripple_a_ > 0.0 || ripple_kr_ > 0.0;
  force_inputs_ = ripple_on_ || coulomb_n_ > 0.0 || lugre_;
  ripple_phase_ = mo.ripple_phase_rad;
  enc_res_ = cfg_.encoder.resolution_m;
  ifm_res_ = cfg_.interferometer.resolution_m;
  ifm_sigma_ = cfg_.interferometer.noise_sigma_m;
  ifm_div_ = cfg_.interferometer.divider;

  kernel_v_ = detail::kernel_for(n_, true);
  kernel_all_ = detail::kernel_for(n_, false);

  // Mechanics at the table's position: each stroke position's discrete systems.
  if (!cfg_.stroke.empty()) {
    const StrokeSchedule& st = cfg_.stroke;
    const std::size_t np = st.x_m.size();
    require(np >= 2 && st.models.size() == np, "stroke schedule needs >= 2 positions, one model each");
    const double h = (st.x_m.back() - st.x_m.front()) / static_cast<double>(np - 1);
    require(std::isfinite(h) && h > 0.0, "stroke positions must be finite and ascending");
    for (std::size_t k = 0; k < np; ++k) {
      require(std::abs(st.x_m[k] - (st.x_m.front() + h * static_cast<double>(k))) <= 1e-9 * (1.0 + std::abs(h)),
              "stroke positions must be evenly spaced");
    }
    require(st.x_m.front() <= 0.0 && st.x_m.back() >= 0.0, "the stroke must contain the start position 0");
    segs_.resize(np);
    for (std::size_t k = 0; k < np; ++k) {
      const ModalModel& m = st.models[k];
      const std::string at = "stroke model " + std::to_string(k) + ": ";
      require(m.omega_rad_s.size() == n && m.omega_rad_s.allFinite() && (m.omega_rad_s.array() >= 0.0).all() &&
                  m.omega_rad_s[0] == 0.0,
              at + "must have the reference's mode count, finite frequencies >= 0, a rigid mode 0");
      require(m.damping.size() == 0 || (m.damping.rows() == n && m.damping.cols() == n && m.damping.allFinite()),
              at + "modal damping must be n x n and finite");
      auto sh = [&](const std::string& p) -> ModeVector {
        auto it = m.shapes.find(p);
        require(it != m.shapes.end() && it->second.size() == n && it->second.allFinite(),
                at + "lacks point '" + p + "' or it is not finite with n entries");
        require(it->second[0] == mm.shapes.at(p)[0], at + "rigid shape at '" + p + "' differs from the reference");
        return it->second;
      };
      detail::StrokeSegment& g = segs_[k];
      g.motor = sh("motor");
      g.guide = sh("guide");
      g.encoder = sh(cfg_.encoder.point);
      g.mirror = sh(cfg_.interferometer.point);
      g.omega2 = m.omega_rad_s.array().square().matrix();
      const Discrete r = discretise(m, g.omega2, Eigen::VectorXd(g.guide), Eigen::VectorXd(g.motor),
                                    Eigen::VectorXd(sh("payload")));
      pack(r.ad_on, r.bd_on, g.on);
      pack(r.ad_off, r.bd_off, g.off);
      g.b3_on = r.bd_on.col(3);
      g.b3_off = r.bd_off.col(3);
    }
    seg_x0_ = st.x_m.front();
    seg_inv_h_ = 1.0 / h;
    xs_a_ = StateVector::Zero(nx_);
    xs_b_ = StateVector::Zero(nx_);
    require(reinterpret_cast<std::uintptr_t>(xs_a_.data()) % 32 == 0 &&
                reinterpret_cast<std::uintptr_t>(xs_b_.data()) % 32 == 0,
            "scratch storage is not 32-byte aligned");
  }
  x_ = StateVector::Zero(nx_);
  static_assert(alignof(Plant) >= 32, "the kernel assumes a 32-byte aligned state");
  require(reinterpret_cast<std::uintptr_t>(x_.data()) % 32 == 0, "state storage is not 32-byte aligned");
  reset(cfg_.interferometer.seed);
}

void Plant::reset(std::uint64_t seed) {
  x_.setZero();
  if (!segs_.empty()) locate_on_stroke();
  encoder_raw_m_ = 0.0;
  tick_ = 0;
  ifm_countdown_ = ifm_div_;
  f_ext_ = 0.0;
  last_coulomb_n_ = 0.0;
  lugre_z_ = 0.0;
  lugre_iters_ = 0;
  tick_mismatches_ = 0;
  noise_.seed_with(seed);
  cur_noise_.seed_with(seed ^ 0xC3A5C85C97CB3127ULL);  // the current sensor's own stream
  sample_interferometer();
  enc_hist_.fill(0.0);
  cur_hist_.fill(0.0);
  hist_pos_ = 0;
  record_sensors();
}

// The newest raw encoder position and current reading into the rings (only
// when a latency or current sensing is configured: the paper rigs skip it).
void Plant::record_sensors() {
  if (!hist_on_) return;
  hist_pos_ = (hist_pos_ + 1) % kHist;
  enc_hist_[hist_pos_] = encoder_raw_m_;
  if (cur_sensed_) {
    double i = x_[2 * n_];
    if (cur_sigma_ > 0.0) i += cur_sigma_ * cur_noise_.normal();
    cur_hist_[hist_pos_] = quantise(i, cur_res_);
  }
}

void Plant::set_state(const StateVector& x) {
  if (x.size() != nx_) throw std::invalid_argument("Plant::set_state: wrong state size");
  x_ = x;
  if (!segs_.empty()) locate_on_stroke();
  encoder_raw_m_ = dot_in_order(phi_encoder_, x_.data(), n_);
}

void Plant::sample_interferometer() {
  double x = dot_in_order(phi_mirror_, x_.data(), n_);
  if (ifm_sigma_ > 0.0) x += ifm_sigma_ * noise_.normal();
  aux_ = quantise(x, ifm_res_);
}

// The tick's input vector before the force terms: the inverter voltage (NaN -> 0, clamped to
// the bus, less the dead-time drop) and the external force; an open winding (drive disabled)
// zeroes the current and the inverter state. Counts a tick mismatch. Shared by step() and
// step_scheduled().
InputVector Plant::drive_input(const fr_actuation_t& act) {
  if (act.tick != static_cast<std::uint32_t>(tick_)) ++tick_mismatches_;
  const int ii = 2 * n_;
  InputVector u;
  u[0] = 0.0;
  if (act.enable != 0) {
    double v = act.voltage_cmd_v;
    if (std::isnan(v)) v = 0.0;
    v = std::clamp(v, -u_max_v_, u_max_v_);
    if (dead_time_gain_v_ > 0.0) {
      v -= dead_time_gain_v_ * std::clamp(x_[ii] / dead_time_band_a_, -1.0, 1.0);
    }
    u[0] = v;
  } else {
    x_[ii] = 0.0;      // open winding: no current ...
    x_[ii + 1] = 0.0;  // ... and no inverter output
  }
  u[1] = f_ext_;
  u[2] = 0.0;
  u[3] = 0.0;
  return u;
}

void Plant::step(const fr_actuation_t& act) {
  if (!segs_.empty()) {
    step_scheduled(act);
    return;
  }
  const bool on = act.enable != 0;
  const int ii = 2 * n_;
  InputVector u = drive_input(act);
  if (force_inputs_) {  // one test for the paper rigs, which have none of these
    // detent A sin(...) plus the thrust ripple k_r i sin(...) (k_r = 0: exactly A sin)
    if (ripple_on_) u[2] = (ripple_a_ + ripple_kr_ * x_[ii]) * std::sin(ripple_k_ * motor_position_m() + ripple_phase_);
    if (coulomb_n_ > 0.0) {
      const StateVector& cva = on ? cv_ad_on_ : cv_ad_off_;
      const InputVector& cvb = on ? cv_bd_on_ : cv_bd_off_;
      const double v_free = cva.dot(x_) + cvb.head<3>().dot(u.head<3>());
      u[3] = std::clamp(-v_free / cvb[3], -coulomb_n_, coulomb_n_);
    } else if (lugre_) {
      const StateVector& cxa = on ? cx_ad_on_ : cx_ad_off_;
      const InputVector& cxb = on ? cx_bd_on_ : cx_bd_off_;
      const double x_free = cxa.dot(x_) + cxb.head<3>().dot(u.head<3>());
      const double x_start = dot_in_order(phi_guide_, x_.data(), n_);
      const double v_start = dot_in_order(phi_guide_, x_.data() + n_, n_);
      u[3] = -lugre_force(x_start, v_start, x_free, cxb[3]);
    }
  }
  last_coulomb_n_ = u[3];

  // no force input (no ripple or friction in the rig, no external force): the
  // kernel that reads the voltage alone, bit for bit what the full one gives
  // (see step_kernel). Chosen on the configuration, not on this tick's values,
  // so the branch does not flip between two large kernels in a moving rig.
  const bool no_force = !force_inputs_ && f_ext_ == 0.0;
  const detail::StepKernel k = no_force ? kernel_v_ : kernel_all_;
  k((on ? pk_on_ : pk_off_).m.data(), x_.data(), u.data(), x_.data());
  if (no_lag_ && on) x_[ii + 1] = u[0];
  encoder_raw_m_ = dot_in_order(phi_encoder_, x_.data(), n_);
  if (hist_on_) record_sensors();

  ++tick_;
  if (--ifm_countdown_ == 0) {  // tick_ % divider == 0, without a 64-bit division per tick
    ifm_countdown_ = ifm_div_;
    sample_interferometer();
  }
}

// Mechanics at the table's position: the segment j and weight a of the rigid
// displacement s = phi_0 q_0 between stroke positions j and j + 1 (clamped to
// the ends), and the shapes blended there, (1 - a) phi_j + a phi_j+1.
void Plant::locate_on_stroke() {
  const double t = (phi_motor_[0] * x_[0] - seg_x0_) * seg_inv_h_;
  const int last = static_cast<int>(segs_.size()) - 2;
  int j = std::isfinite(t) ? static_cast<int>(std::floor(t)) : 0;
  j = std::clamp(j, 0, last);
  const double a = std::clamp(t - static_cast<double>(j), 0.0, 1.0);
  seg_j_ = j;
  seg_a_ = a;
  const detail::StrokeSegment& g0 = segs_[static_cast<std::size_t>(j)];
  const detail::StrokeSegment& g1 = segs_[static_cast<std::size_t>(j + 1)];
  const double b = 1.0 - a;
  phi_motor_ = b * g0.motor + a * g1.motor;
  phi_guide_ = b * g0.guide + a * g1.guide;
  phi_encoder_ = b * g0.encoder + a * g1.encoder;
  phi_mirror_ = b * g0.mirror + a * g1.mirror;
}

// One tick with the stroke schedule: the two neighbouring positions' exact ZOH
// systems, blended with the weight of the tick start, x' = (1 - a) S_j [x; u] +
// a S_j+1 [x; u]. The friction force enters linearly, x'(F) = x'(0) + F b3, so the
// Karnopp / LuGre solves see the guide functional of the tick start and the
// blended guide-force column, consistent with the state they produce.
void Plant::step_scheduled(const fr_actuation_t& act) {
  const bool on = act.enable != 0;
  const int ii = 2 * n_;
  InputVector u = drive_input(act);
  if (ripple_on_) u[2] = (ripple_a_ + ripple_kr_ * x_[ii]) * std::sin(ripple_k_ * motor_position_m() + ripple_phase_);

  const detail::StrokeSegment& g0 = segs_[static_cast<std::size_t>(seg_j_)];
  const detail::StrokeSegment& g1 = segs_[static_cast<std::size_t>(seg_j_ + 1)];
  const double a = seg_a_, b = 1.0 - a;
  kernel_all_((on ? g0.on : g0.off).m.data(), x_.data(), u.data(), xs_a_.data());
  kernel_all_((on ? g1.on : g1.off).m.data(), x_.data(), u.data(), xs_b_.data());
  if (coulomb_n_ > 0.0 || lugre_) {
    const StateVector& c0 = on ? g0.b3_on : g0.b3_off;
    const StateVector& c1 = on ? g1.b3_on : g1.b3_off;
    double f = 0.0;
    if (coulomb_n_ > 0.0) {
      double v_free = 0.0, bv = 0.0;
      for (int k = 0; k < n_; ++k) {
        v_free += phi_guide_[k] * (b * xs_a_[n_ + k] + a * xs_b_[n_ + k]);
        bv += phi_guide_[k] * (b * c0[n_ + k] + a * c1[n_ + k]);
      }
      f = std::clamp(-v_free / bv, -coulomb_n_, coulomb_n_);
    } else {
      double x_free = 0.0, bx = 0.0;
      for (int k = 0; k < n_; ++k) {
        x_free += phi_guide_[k] * (b * xs_a_[k] + a * xs_b_[k]);
        bx += phi_guide_[k] * (b * c0[k] + a * c1[k]);
      }
      const double x_start = dot_in_order(phi_guide_, x_.data(), n_);
      const double v_start = dot_in_order(phi_guide_, x_.data() + n_, n_);
      f = -lugre_force(x_start, v_start, x_free, bx);
    }
    u[3] = f;
    for (int k = 0; k < nx_; ++k) x_[k] = b * (xs_a_[k] + f * c0[k]) + a * (xs_b_[k] + f * c1[k]);
  } else {
    for (int k = 0; k < nx_; ++k) x_[k] = b * xs_a_[k] + a * xs_b_[k];
  }
  last_coulomb_n_ = u[3];
  if (no_lag_ && on) x_[ii + 1] = u[0];
  locate_on_stroke();
  encoder_raw_m_ = dot_in_order(phi_encoder_, x_.data(), n_);
  if (hist_on_) record_sensors();

  ++tick_;
  if (--ifm_countdown_ == 0) {
    ifm_countdown_ = ifm_div_;
    sample_interferometer();
  }
}

// The LuGre force F (on the guide, opposing the motion: the mechanics get -F)
// held over this tick. With z_s the bristle deflection at the tick start and
// dx the guide's travel over the tick, the LuGre bristle ODE along the path,
// dz/dx = 1 - sigma0 sign(dx) z / g, is solved exactly for g held at the tick
// start: z_e = z_ss + (z_s - z_ss) exp(-sigma0 |dx| / g), z_ss = sign(dx) g / sigma0.
// The held force is the tick mean of sigma0 z (trapezoid) + sigma1 z':
//   F = sigma0 (z_s + z_e) / 2 + sigma1 (z_e - z_s) / dt = sigma0 z_s + k1 (z_e - z_s),
// and dx = x_free - bx F - x_start is the travel the ZOH gives with F held
// (bx > 0: the guide's end position per unit force). h(F) = F - G(F) has
// h' = 1 + k1 bx dz_e/ddx >= 1 (z_s is first clamped to |z| <= g / sigma0, the
// LuGre invariant when g is constant; with a Stribeck drop of g it is the
// instantaneous slip to the lower bound), so the root is unique and lies in
// [sigma0 z_s - k1 (z_max + z_s), sigma0 z_s + k1 (z_max - z_s)]: Newton from the
// last tick's force, bisecting whenever a step leaves the bracket.
double Plant::lugre_force(double x_s, double v_s, double x_free, double bx) {
  double g = lg_fc_;
  if (lg_fs_ > lg_fc_) {
    const double r = v_s / lg_vs_;
    g += (lg_fs_ - lg_fc_) * std::exp(-r * r);
  }
  const double zmax = g / lg_s0_;
  const double zs = std::clamp(lugre_z_, -zmax, zmax);
  const double k1 = 0.5 * lg_s0_ + lg_s1_ / dt_;
  const double base = lg_s0_ * zs;
  double lo = base - k1 * (zmax + zs);
  double hi = base + k1 * (zmax - zs);
  const auto bristle = [&](double dx, double& dz) {  // z_e(dx) and dz_e/ddx
    if (dx >= 0.0) {
      const double e = std::exp(-dx / zmax);
      dz = (1.0 - zs / zmax) * e;
      return zmax + (zs - zmax) * e;
    }
    const double e = std::exp(dx / zmax);
    dz = (1.0 + zs / zmax) * e;
    return -zmax + (zs + zmax) * e;
  };
  double f = std::clamp(-last_coulomb_n_, lo, hi);
  double ze = zs;
  int it = 0;
  for (; it < 100; ++it) {
    double dz = 0.0;
    ze = bristle(x_free - bx * f - x_s, dz);
    const double h = f - base - k1 * (ze - zs);
    if (h == 0.0) break;
    if (h > 0.0) {
      hi = f;
    } else {
      lo = f;
    }
    double fn = f - h / (1.0 + k1 * bx * dz);
    if (!(fn > lo && fn < hi)) fn = 0.5 * (lo + hi);
    const bool done = std::abs(fn - f) <= 1e-13 * g || hi - lo <= 1e-13 * g;
    if (done) {  // z at the converged force to first order (the step is at round-off)
      ze -= dz * bx * (fn - f);
      f = fn;
      break;
    }
    f = fn;
  }
  lugre_iters_ = it + 1;
  lugre_z_ = ze;
  return f;
}

ModeVector Plant::shape_here(const std::string& point) const {
  const ModeVector& ref = shapes_.at(point);
  if (segs_.empty()) return ref;
  const std::size_t j = static_cast<std::size_t>(seg_j_);
  return (1.0 - seg_a_) * ModeVector(cfg_.stroke.models[j].shapes.at(point)) +
         seg_a_ * ModeVector(cfg_.stroke.models[j + 1].shapes.at(point));
}

double Plant::position_m(const std::string& point) const {
  if (segs_.empty()) return shapes_.at(point).dot(x_.head(n_));
  return shape_here(point).dot(x_.head(n_));
}

double Plant::velocity_m_s(const std::string& point) const {
  if (segs_.empty()) return shapes_.at(point).dot(x_.segment(n_, n_));
  return shape_here(point).dot(x_.segment(n_, n_));
}

double Plant::mechanical_energy_j() const {
  const auto q = x_.head(n_);
  const auto qd = x_.segment(n_, n_);
  if (!segs_.empty()) {
    const std::size_t j = static_cast<std::size_t>(seg_j_);
    const ModeVector w2 = (1.0 - seg_a_) * segs_[j].omega2 + seg_a_ * segs_[j + 1].omega2;
    return 0.5 * qd.squaredNorm() + 0.5 * (w2.array() * q.array().square()).sum();
  }
  return 0.5 * qd.squaredNorm() + 0.5 * (omega2_.array() * q.array().square()).sum();
}

}  // namespace feedrig::sim
